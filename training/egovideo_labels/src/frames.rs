//! Video frames on disk in the EPIC-KITCHENS-100 `rgb_frames` layout:
//! `<frames dir>/<video_id>/frame_<10-digit number>.jpg` (1-based; `.png` is read too).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use opencv::core::Mat;
use opencv::prelude::*;

#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    #[error("{path}: no frames folder for this video")]
    NoVideo { path: PathBuf },
    #[error("frame {frame} of {video}: no such file")]
    Missing { video: String, frame: u32 },
    #[error("{path}: does not decode as an image")]
    Decode { path: PathBuf },
    #[error("{path}: {size:?}, the video's first frame is {expected:?}")]
    Size {
        path: PathBuf,
        size: (usize, usize),
        expected: (usize, usize),
    },
    #[error("{0}")]
    OpenCv(#[from] opencv::Error),
}

/// The frames of one video, listed once.
#[derive(Debug, Clone)]
pub struct VideoFrames {
    pub video_id: String,
    files: BTreeMap<u32, PathBuf>,
}

pub fn frame_number(name: &str) -> Option<u32> {
    let stem = name.strip_prefix("frame_")?;
    let digits = stem.split('.').next()?;
    let ext = stem.rsplit('.').next()?;
    if !matches!(ext, "jpg" | "jpeg" | "png") {
        return None;
    }
    digits.parse().ok()
}

impl VideoFrames {
    pub fn open(root: &Path, video_id: &str) -> Result<Self, FrameError> {
        let dir = root.join(video_id);
        let rd = std::fs::read_dir(&dir).map_err(|_| FrameError::NoVideo { path: dir.clone() })?;
        let mut files = BTreeMap::new();
        for e in rd.flatten() {
            if let Some(n) = e.file_name().to_str().and_then(frame_number) {
                files.insert(n, e.path());
            }
        }
        Ok(Self {
            video_id: video_id.to_string(),
            files,
        })
    }
    pub fn last_frame(&self) -> Option<u32> {
        self.files.keys().next_back().copied()
    }
    pub fn contains(&self, frame: u32) -> bool {
        self.files.contains_key(&frame)
    }
    /// The frame as 8-bit BGR.
    pub fn read(&self, frame: u32) -> Result<Mat, FrameError> {
        let path = self.files.get(&frame).ok_or_else(|| FrameError::Missing {
            video: self.video_id.clone(),
            frame,
        })?;
        let img = opencv::imgcodecs::imread(path, opencv::imgcodecs::IMREAD_COLOR)?;
        if img.empty() || img.cols() <= 0 {
            return Err(FrameError::Decode { path: path.clone() });
        }
        Ok(img)
    }
    pub fn path(&self, frame: u32) -> Option<&Path> {
        self.files.get(&frame).map(|p| p.as_path())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_names() {
        assert_eq!(frame_number("frame_0000000042.jpg"), Some(42));
        assert_eq!(frame_number("frame_0000000042.png"), Some(42));
        assert_eq!(frame_number("frame_x.jpg"), None);
        assert_eq!(frame_number("thumbs.db"), None);
    }

    #[test]
    fn a_frame_that_does_not_decode_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("V")).unwrap();
        std::fs::write(dir.path().join("V/frame_0000000001.jpg"), b"not a jpeg").unwrap();
        let v = VideoFrames::open(dir.path(), "V").unwrap();
        assert_eq!(v.last_frame(), Some(1));
        let e = v.read(1).unwrap_err();
        assert!(matches!(e, FrameError::Decode { .. }), "{e}");
        assert!(matches!(v.read(2).unwrap_err(), FrameError::Missing { .. }));
    }
}
