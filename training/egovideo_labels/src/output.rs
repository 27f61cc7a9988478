//! Writes crops in the layout the GAT training reads (`affgrasp-gat-crops/1`, as
//! `training/gat_training/datagen/dataset.py` and `gat_segmenter::crops` define it):
//! `index.json`, `rgb/<id>.png`, `depth/<id>.png`, `label/<id>.png`. Video gives no depth: the
//! depth PNGs are all 0 ("no return"), so train with the depth injector off (the paper's
//! Depth-Anything pseudo-depth is not available here).

use std::path::{Path, PathBuf};

use opencv::core::{Mat, Rect, Scalar, Size, Vector, BORDER_CONSTANT, CV_16UC1, CV_8UC1};
use opencv::imgproc;
use opencv::prelude::*;
use serde::Serialize;

use crate::geometry::{BoxPx, Pt};
use crate::vocab::AFFORDANCES;

pub const CROPS_SCHEMA: &str = "affgrasp-gat-crops/1";

#[derive(Debug, Clone, Serialize)]
pub struct SampleMeta {
    pub id: String,
    pub tool: String,
    pub affordance: String,
    pub video_id: String,
    pub narration_id: String,
    pub use_narration_id: Option<String>,
    /// the pre-contact frame the crop is cut from
    pub frame: u32,
    pub contact_frame: u32,
    pub frame_size: [usize; 2],
    pub object_box: BoxPx,
    /// the square crop in frame pixels (may reach outside the frame: padded with 0)
    pub crop_box: BoxPx,
    pub grasp_point: Pt,
    pub functional_point: Pt,
    pub functional_source: String,
    pub segmenter: String,
}

#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: could not write the image")]
    Write { path: PathBuf },
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
}

pub struct CropWriter {
    dir: PathBuf,
    size: i32,
    samples: Vec<SampleMeta>,
    generator: serde_json::Value,
}

/// Cuts `crop` (frame pixels, may leave the frame) out of `img`, zero-padded, resized to
/// `size x size` with `interp`.
pub fn cut(img: &Mat, crop: &BoxPx, size: i32, interp: i32) -> opencv::Result<Mat> {
    let (w, h) = (img.cols(), img.rows());
    let x0 = crop.x0.round() as i32;
    let y0 = crop.y0.round() as i32;
    let side = (crop.width().round() as i32).max(1);
    let (pl, pt) = ((-x0).max(0), (-y0).max(0));
    let (pr, pb) = ((x0 + side - w).max(0), (y0 + side - h).max(0));
    let mut padded = Mat::default();
    opencv::core::copy_make_border(
        img,
        &mut padded,
        pt,
        pb,
        pl,
        pr,
        BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    let roi = Mat::roi(&padded, Rect::new(x0 + pl, y0 + pt, side, side))?;
    let mut out = Mat::default();
    imgproc::resize(&roi, &mut out, Size::new(size, size), 0.0, 0.0, interp)?;
    Ok(out)
}

pub fn labels_to_mat(labels: &[u8], w: usize, h: usize) -> opencv::Result<Mat> {
    let mut m = Mat::new_rows_cols_with_default(h as i32, w as i32, CV_8UC1, Scalar::all(0.0))?;
    m.data_bytes_mut()?.copy_from_slice(labels);
    Ok(m)
}

fn imwrite(path: &Path, m: &Mat) -> Result<(), OutputError> {
    if !opencv::imgcodecs::imwrite(path, m, &Vector::new())? {
        return Err(OutputError::Write {
            path: path.to_path_buf(),
        });
    }
    Ok(())
}

impl CropWriter {
    pub fn create(
        dir: &Path,
        size: i32,
        generator: serde_json::Value,
    ) -> Result<Self, OutputError> {
        for sub in ["rgb", "depth", "label"] {
            let p = dir.join(sub);
            std::fs::create_dir_all(&p).map_err(|source| OutputError::Io { path: p, source })?;
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            size,
            samples: Vec::new(),
            generator,
        })
    }

    /// `labels`: per frame pixel, 0 = background, k = AFFORDANCES[k - 1].
    pub fn write(
        &mut self,
        frame: &Mat,
        labels: &[u8],
        mut meta: SampleMeta,
    ) -> Result<(), OutputError> {
        let id = format!("{:06}", self.samples.len());
        let rgb = cut(frame, &meta.crop_box, self.size, imgproc::INTER_AREA)?;
        let lab = labels_to_mat(labels, frame.cols() as usize, frame.rows() as usize)?;
        let lab = cut(&lab, &meta.crop_box, self.size, imgproc::INTER_NEAREST)?;
        let depth =
            Mat::new_rows_cols_with_default(self.size, self.size, CV_16UC1, Scalar::all(0.0))?;
        imwrite(&self.dir.join("rgb").join(format!("{id}.png")), &rgb)?;
        imwrite(&self.dir.join("depth").join(format!("{id}.png")), &depth)?;
        imwrite(&self.dir.join("label").join(format!("{id}.png")), &lab)?;
        meta.id = id;
        self.samples.push(meta);
        Ok(())
    }

    pub fn len(&self) -> usize {
        self.samples.len()
    }
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    pub fn finish(self) -> Result<PathBuf, OutputError> {
        let index = serde_json::json!({
            "schema": CROPS_SCHEMA,
            "classes": AFFORDANCES,
            "background": 0,
            "image_size": [self.size, self.size],
            "depth": "uint16 PNG, millimetres along the optical axis, 0 = no return (video: no depth, all 0)",
            "label": "uint8 PNG, 0 = background, k = classes[k-1] (pseudo-labels from egocentric video)",
            "generator": self.generator,
            "samples": self.samples,
        });
        let p = self.dir.join("index.json");
        let text = serde_json::to_string_pretty(&index).unwrap_or_default();
        std::fs::write(&p, text).map_err(|source| OutputError::Io {
            path: p.clone(),
            source,
        })?;
        Ok(p)
    }
}
