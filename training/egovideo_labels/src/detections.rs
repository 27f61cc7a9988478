//! Per-frame hand and object detections, one JSON Lines file per video
//! (`<detections dir>/<video_id>.jsonl`), following the EPIC-KITCHENS-100 hand-object detections
//! (the 100DOH detector's output: hand boxes with side, contact state and offset to the object in
//! contact; object boxes; scores; coordinates normalised to [0, 1]). One line per frame:
//!
//! ```json
//! {"video_id": "P01_01", "frame_number": 18,
//!  "hands": [{"bbox": {"left": 0.32, "top": 0.41, "right": 0.44, "bottom": 0.55}, "score": 0.88,
//!             "side": "right", "state": "portable_object", "object_offset": {"x": 0.02, "y": 0.07}}],
//!  "objects": [{"bbox": {"left": 0.33, "top": 0.46, "right": 0.46, "bottom": 0.64}, "score": 0.53}]}
//! ```
//!
//! `state` is one of `no_contact`, `self_contact`, `another_person`, `portable_object`,
//! `stationary_object` (the EPIC enum, lower case). `object_offset` is the vector from the hand box
//! centre to the centre of the object in contact, in normalised coordinates (0, 0 when none).
//! A frame with no line has no detections.

use std::collections::HashMap;
use std::io::BufRead;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::geometry::{BoxPx, Pt};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NormBox {
    pub left: f32,
    pub top: f32,
    pub right: f32,
    pub bottom: f32,
}

impl NormBox {
    pub fn to_px(&self, w: usize, h: usize) -> BoxPx {
        BoxPx::new(
            self.left * w as f32,
            self.top * h as f32,
            self.right * w as f32,
            self.bottom * h as f32,
        )
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HandState {
    NoContact,
    SelfContact,
    AnotherPerson,
    PortableObject,
    StationaryObject,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    Left,
    Right,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Offset {
    pub x: f32,
    pub y: f32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hand {
    pub bbox: NormBox,
    pub score: f32,
    pub side: Side,
    pub state: HandState,
    #[serde(default)]
    pub object_offset: Option<Offset>,
}

impl Hand {
    /// In contact with an object (portable or stationary).
    pub fn in_object_contact(&self) -> bool {
        matches!(
            self.state,
            HandState::PortableObject | HandState::StationaryObject
        )
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Object {
    pub bbox: NormBox,
    pub score: f32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameDetections {
    pub video_id: String,
    pub frame_number: u32,
    #[serde(default)]
    pub hands: Vec<Hand>,
    #[serde(default)]
    pub objects: Vec<Object>,
}

impl FrameDetections {
    /// The hands in contact with an object, each with the object it touches: the object box whose
    /// centre is nearest to the hand centre plus its offset, among those that overlap the hand box
    /// grown by half its size.
    pub fn contacts(&self, w: usize, h: usize) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for (hi, hand) in self.hands.iter().enumerate() {
            if !hand.in_object_contact() {
                continue;
            }
            let hb = hand.bbox.to_px(w, h);
            let off = hand.object_offset.unwrap_or(Offset { x: 0.0, y: 0.0 });
            let aim = Pt::new(
                hb.centre().x + off.x * w as f32,
                hb.centre().y + off.y * h as f32,
            );
            let reach = hb.expand(0.5);
            let best = self
                .objects
                .iter()
                .enumerate()
                .filter(|(_, o)| o.bbox.to_px(w, h).intersection(&reach).is_some())
                .min_by(|a, b| {
                    let da = a.1.bbox.to_px(w, h).centre().dist2(&aim);
                    let db = b.1.bbox.to_px(w, h).centre().dist2(&aim);
                    da.total_cmp(&db)
                });
            if let Some((oi, _)) = best {
                out.push((hi, oi));
            }
        }
        out
    }

    pub fn any_object_contact(&self) -> bool {
        self.hands.iter().any(|h| h.in_object_contact())
    }
}

#[derive(Debug, thiserror::Error)]
pub enum DetectionsError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}:{line}: {reason}")]
    BadLine {
        path: PathBuf,
        line: usize,
        reason: String,
    },
}

/// The detections of one video, by frame number.
#[derive(Debug, Clone, Default)]
pub struct VideoDetections {
    pub frames: HashMap<u32, FrameDetections>,
}

impl VideoDetections {
    pub fn get(&self, frame: u32) -> Option<&FrameDetections> {
        self.frames.get(&frame)
    }
    pub fn is_empty(&self) -> bool {
        self.frames
            .values()
            .all(|f| f.hands.is_empty() && f.objects.is_empty())
    }
}

pub fn read_video_detections(
    path: &Path,
    video_id: &str,
) -> Result<VideoDetections, DetectionsError> {
    let file = std::fs::File::open(path).map_err(|source| DetectionsError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut out = VideoDetections::default();
    for (i, line) in std::io::BufReader::new(file).lines().enumerate() {
        let n = i + 1;
        let line = line.map_err(|source| DetectionsError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        if line.trim().is_empty() {
            continue;
        }
        let bad = |reason: String| DetectionsError::BadLine {
            path: path.to_path_buf(),
            line: n,
            reason,
        };
        let f: FrameDetections = serde_json::from_str(&line).map_err(|e| bad(e.to_string()))?;
        if f.video_id != video_id {
            return Err(bad(format!(
                "video_id {:?} in the file of video {video_id:?}",
                f.video_id
            )));
        }
        for b in f
            .hands
            .iter()
            .map(|h| &h.bbox)
            .chain(f.objects.iter().map(|o| &o.bbox))
        {
            let ok = [b.left, b.top, b.right, b.bottom]
                .iter()
                .all(|v| v.is_finite() && (-0.01..=1.01).contains(v))
                && b.right > b.left
                && b.bottom > b.top;
            if !ok {
                return Err(bad(format!(
                    "box {b:?} is not a normalised left < right, top < bottom box"
                )));
            }
        }
        out.frames.insert(f.frame_number, f);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    #[test]
    fn reads_lines_and_associates_contacts() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("V.jsonl");
        let mut f = std::fs::File::create(&p).unwrap();
        writeln!(f, r#"{{"video_id":"V","frame_number":3,"hands":[{{"bbox":{{"left":0.1,"top":0.1,"right":0.3,"bottom":0.3}},"score":0.9,"side":"right","state":"portable_object","object_offset":{{"x":0.2,"y":0.0}}}}],"objects":[{{"bbox":{{"left":0.0,"top":0.0,"right":0.12,"bottom":0.12}},"score":0.5}},{{"bbox":{{"left":0.3,"top":0.1,"right":0.5,"bottom":0.3}},"score":0.6}}]}}"#).unwrap();
        writeln!(f).unwrap();
        let d = read_video_detections(&p, "V").unwrap();
        let fr = d.get(3).unwrap();
        assert_eq!(fr.contacts(100, 100), vec![(0, 1)]);
        assert!(d.get(4).is_none());
    }

    #[test]
    fn a_bad_line_names_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("V.jsonl");
        std::fs::write(&p, "{\"video_id\":\"V\",\"frame_number\":1}\n{\"video_id\":\"V\",\"frame_number\":\"two\"}\n").unwrap();
        let msg = read_video_detections(&p, "V").unwrap_err().to_string();
        assert!(msg.contains("V.jsonl:2:"), "{msg}");
        std::fs::write(&p, "{\"video_id\":\"V\",\"frame_number\":1,\"objects\":[{\"bbox\":{\"left\":0.5,\"top\":0.1,\"right\":0.2,\"bottom\":0.3},\"score\":1}]}\n").unwrap();
        let msg = read_video_detections(&p, "V").unwrap_err().to_string();
        assert!(
            msg.contains("V.jsonl:1:") && msg.contains("left < right"),
            "{msg}"
        );
    }
}
