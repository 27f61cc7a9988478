//! Crop datasets on disk (schema `affgrasp-gat-crops/1`, written by `python -m gat_training
//! generate`, e.g. AED-sim) and the PNG reading/writing they need.
//!
//! `index.json` lists the samples; `rgb/<id>.png` (RGB8), `depth/<id>.png` (16-bit grey,
//! millimetres, 0 = no return), `label/<id>.png` (8-bit grey, 0 = background, k = classes[k-1]).

use std::fs::File;
use std::io::{BufReader, BufWriter};
use std::path::{Path, PathBuf};

use serde::Deserialize;

pub const CROPS_SCHEMA: &str = "affgrasp-gat-crops/1";

#[derive(Debug, thiserror::Error)]
pub enum CropsError {
    #[error("{path}: {reason}")]
    Io { path: PathBuf, reason: String },
    #[error("{path}: invalid dataset index: {reason}")]
    BadIndex { path: PathBuf, reason: String },
    #[error("{path}: {reason}")]
    BadImage { path: PathBuf, reason: String },
}

fn io_err(path: &Path, e: impl std::fmt::Display) -> CropsError {
    CropsError::Io {
        path: path.into(),
        reason: e.to_string(),
    }
}

/// An image: `channels` interleaved samples per pixel, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Image<T> {
    pub width: usize,
    pub height: usize,
    pub channels: usize,
    pub data: Vec<T>,
}

fn decode(path: &Path) -> Result<(png::OutputInfo, Vec<u8>), CropsError> {
    let file = File::open(path).map_err(|e| io_err(path, e))?;
    let mut dec = png::Decoder::new(BufReader::new(file));
    dec.set_transformations(png::Transformations::EXPAND);
    let mut reader = dec.read_info().map_err(|e| CropsError::BadImage {
        path: path.into(),
        reason: e.to_string(),
    })?;
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| CropsError::BadImage {
            path: path.into(),
            reason: "image too large".into(),
        })?;
    let mut buf = vec![0u8; size];
    let info = reader
        .next_frame(&mut buf)
        .map_err(|e| CropsError::BadImage {
            path: path.into(),
            reason: e.to_string(),
        })?;
    buf.truncate(info.buffer_size());
    Ok((info, buf))
}

/// An 8-bit RGB (or RGBA / grey, converted) PNG as RGB.
pub fn read_rgb(path: &Path) -> Result<Image<u8>, CropsError> {
    let (info, buf) = decode(path)?;
    if info.bit_depth != png::BitDepth::Eight {
        return Err(CropsError::BadImage {
            path: path.into(),
            reason: format!("{:?} bits, expected 8", info.bit_depth),
        });
    }
    let (w, h) = (info.width as usize, info.height as usize);
    let data = match info.color_type {
        png::ColorType::Rgb => buf,
        png::ColorType::Rgba => buf
            .chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect(),
        png::ColorType::Grayscale => buf.iter().flat_map(|&v| [v, v, v]).collect(),
        png::ColorType::GrayscaleAlpha => buf
            .chunks_exact(2)
            .flat_map(|p| [p[0], p[0], p[0]])
            .collect(),
        png::ColorType::Indexed => {
            return Err(CropsError::BadImage {
                path: path.into(),
                reason: "indexed colour not expanded".into(),
            })
        }
    };
    Ok(Image {
        width: w,
        height: h,
        channels: 3,
        data,
    })
}

/// An 8-bit single-channel PNG (labels).
pub fn read_gray8(path: &Path) -> Result<Image<u8>, CropsError> {
    let (info, buf) = decode(path)?;
    if info.color_type != png::ColorType::Grayscale || info.bit_depth != png::BitDepth::Eight {
        return Err(CropsError::BadImage {
            path: path.into(),
            reason: format!(
                "{:?} {:?}, expected 8-bit grey",
                info.color_type, info.bit_depth
            ),
        });
    }
    Ok(Image {
        width: info.width as usize,
        height: info.height as usize,
        channels: 1,
        data: buf,
    })
}

/// A 16-bit single-channel PNG (depth in millimetres).
pub fn read_gray16(path: &Path) -> Result<Image<u16>, CropsError> {
    let (info, buf) = decode(path)?;
    if info.color_type != png::ColorType::Grayscale || info.bit_depth != png::BitDepth::Sixteen {
        return Err(CropsError::BadImage {
            path: path.into(),
            reason: format!(
                "{:?} {:?}, expected 16-bit grey",
                info.color_type, info.bit_depth
            ),
        });
    }
    let data = buf
        .chunks_exact(2)
        .map(|b| u16::from_be_bytes([b[0], b[1]]))
        .collect();
    Ok(Image {
        width: info.width as usize,
        height: info.height as usize,
        channels: 1,
        data,
    })
}

pub fn write_rgb(path: &Path, img: &Image<u8>) -> Result<(), CropsError> {
    let file = File::create(path).map_err(|e| io_err(path, e))?;
    let mut enc = png::Encoder::new(BufWriter::new(file), img.width as u32, img.height as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().map_err(|e| io_err(path, e))?;
    w.write_image_data(&img.data).map_err(|e| io_err(path, e))?;
    w.finish().map_err(|e| io_err(path, e))
}

#[derive(Debug, Clone, Deserialize)]
pub struct SampleInfo {
    pub id: String,
    #[serde(default)]
    pub tool: Option<String>,
    #[serde(default)]
    pub affordance: Option<String>,
}

#[derive(Debug, Clone, Deserialize)]
struct Index {
    schema: String,
    classes: Vec<String>,
    samples: Vec<SampleInfo>,
    #[serde(default)]
    generator: serde_json::Value,
}

/// One crop with its ground truth.
#[derive(Debug, Clone)]
pub struct CropSample {
    pub info: SampleInfo,
    pub rgb: Image<u8>,
    /// metres, 0 = no return
    pub depth_m: Vec<f32>,
    pub label: Image<u8>,
}

#[derive(Debug, Clone)]
pub struct CropDataset {
    pub dir: PathBuf,
    pub classes: Vec<String>,
    pub samples: Vec<SampleInfo>,
    pub generator: serde_json::Value,
}

impl CropDataset {
    pub fn open(dir: impl AsRef<Path>) -> Result<Self, CropsError> {
        let dir = dir.as_ref().to_path_buf();
        let path = dir.join("index.json");
        let text = std::fs::read_to_string(&path).map_err(|e| io_err(&path, e))?;
        let index: Index = serde_json::from_str(&text).map_err(|e| CropsError::BadIndex {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        if index.schema != CROPS_SCHEMA {
            return Err(CropsError::BadIndex {
                path,
                reason: format!("schema {:?}, expected {CROPS_SCHEMA:?}", index.schema),
            });
        }
        Ok(Self {
            dir,
            classes: index.classes,
            samples: index.samples,
            generator: index.generator,
        })
    }

    pub fn len(&self) -> usize {
        self.samples.len()
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    pub fn load(&self, i: usize) -> Result<CropSample, CropsError> {
        let info = self.samples[i].clone();
        let rgb = read_rgb(&self.dir.join("rgb").join(format!("{}.png", info.id)))?;
        let dpath = self.dir.join("depth").join(format!("{}.png", info.id));
        let depth = read_gray16(&dpath)?;
        let lpath = self.dir.join("label").join(format!("{}.png", info.id));
        let label = read_gray8(&lpath)?;
        for (p, w, h) in [
            (&dpath, depth.width, depth.height),
            (&lpath, label.width, label.height),
        ] {
            if (w, h) != (rgb.width, rgb.height) {
                return Err(CropsError::BadImage {
                    path: p.clone(),
                    reason: format!("{w}x{h}, the RGB crop is {}x{}", rgb.width, rgb.height),
                });
            }
        }
        let depth_m = depth
            .data
            .iter()
            .map(|&mm| f32::from(mm) / 1000.0)
            .collect();
        Ok(CropSample {
            info,
            rgb,
            depth_m,
            label,
        })
    }
}
