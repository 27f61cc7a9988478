//! sensor_msgs/Image to and from plain buffers: depth (32FC1 metres or 16UC1 millimetres), colour
//! (rgb8 / bgr8) and masks (mono8, 0 or 255).

use thiserror::Error;

use affgrasp_wire::standard::{Header, Image};

#[derive(Debug, Error, PartialEq)]
pub enum ImageError {
    #[error("image encoding `{got}` is not one of {want}")]
    Encoding { got: String, want: &'static str },
    #[error("image {width}x{height} with step {step} needs {need} bytes of data, it has {have}")]
    Size {
        width: u32,
        height: u32,
        step: u32,
        need: usize,
        have: usize,
    },
    #[error("big-endian image data is not supported")]
    BigEndian,
    #[error("box at ({x}, {y}) of {w}x{h} px is empty or not inside the {width}x{height} image")]
    BoxOutside {
        x: u32,
        y: u32,
        w: u32,
        h: u32,
        width: u32,
        height: u32,
    },
}

fn check(img: &Image, bytes_per_pixel: usize) -> Result<(usize, usize, usize), ImageError> {
    if img.is_bigendian != 0 && bytes_per_pixel > 1 {
        return Err(ImageError::BigEndian);
    }
    let (w, h, step) = (img.width as usize, img.height as usize, img.step as usize);
    // saturating: the sizes come from a message, and no buffer holds usize::MAX bytes
    let row = w.saturating_mul(bytes_per_pixel);
    let need = if h == 0 {
        0
    } else {
        step.saturating_mul(h - 1).saturating_add(row)
    };
    if step < row || img.data.len() < need {
        return Err(ImageError::Size {
            width: img.width,
            height: img.height,
            step: img.step,
            need,
            have: img.data.len(),
        });
    }
    Ok((w, h, step))
}

/// Depth in metres, row-major, 0.0 where there is no measurement (NaN and inf become 0).
pub fn depth_metres(img: &Image) -> Result<Vec<f32>, ImageError> {
    match img.encoding.as_str() {
        "32FC1" => {
            let (w, h, step) = check(img, 4)?;
            let mut out = Vec::with_capacity(w * h);
            for r in 0..h {
                let row = &img.data[r * step..r * step + w * 4];
                out.extend(row.chunks_exact(4).map(|b| {
                    let v = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
                    if v.is_finite() && v > 0.0 {
                        v
                    } else {
                        0.0
                    }
                }));
            }
            Ok(out)
        }
        "16UC1" | "mono16" => {
            let (w, h, step) = check(img, 2)?;
            let mut out = Vec::with_capacity(w * h);
            for r in 0..h {
                let row = &img.data[r * step..r * step + w * 2];
                out.extend(
                    row.chunks_exact(2)
                        .map(|b| u16::from_le_bytes([b[0], b[1]]) as f32 / 1000.0),
                );
            }
            Ok(out)
        }
        other => Err(ImageError::Encoding {
            got: other.into(),
            want: "32FC1, 16UC1",
        }),
    }
}

/// Colour as packed RGB bytes, row-major.
pub fn rgb_bytes(img: &Image) -> Result<Vec<u8>, ImageError> {
    let swap = match img.encoding.as_str() {
        "rgb8" => false,
        "bgr8" => true,
        other => {
            return Err(ImageError::Encoding {
                got: other.into(),
                want: "rgb8, bgr8",
            })
        }
    };
    let (w, h, step) = check(img, 3)?;
    let mut out = Vec::with_capacity(w * h * 3);
    for r in 0..h {
        let row = &img.data[r * step..r * step + w * 3];
        if swap {
            out.extend(row.chunks_exact(3).flat_map(|p| [p[2], p[1], p[0]]));
        } else {
            out.extend_from_slice(row);
        }
    }
    Ok(out)
}

/// A mono8 mask as booleans (non-zero = set).
pub fn mask_bools(img: &Image) -> Result<Vec<bool>, ImageError> {
    if img.encoding != "mono8" && img.encoding != "8UC1" {
        return Err(ImageError::Encoding {
            got: img.encoding.clone(),
            want: "mono8, 8UC1",
        });
    }
    let (w, h, step) = check(img, 1)?;
    Ok((0..h)
        .flat_map(|r| img.data[r * step..r * step + w].iter().map(|v| *v != 0))
        .collect())
}

/// Checks that `bbox` (x, y, w, h) is non-empty and lies inside a `width x height` image, in
/// arithmetic that cannot overflow (a box from a request is untrusted).
pub fn box_in_image(bbox: (u32, u32, u32, u32), width: u32, height: u32) -> Result<(), ImageError> {
    let (x, y, w, h) = bbox;
    let inside = w > 0
        && h > 0
        && u64::from(x) + u64::from(w) <= u64::from(width)
        && u64::from(y) + u64::from(h) <= u64::from(height);
    if inside {
        Ok(())
    } else {
        Err(ImageError::BoxOutside {
            x,
            y,
            w,
            h,
            width,
            height,
        })
    }
}

/// A mono8 mask local to `bbox` (x, y, w, h) placed into a full `width x height` image.
pub fn mask_in_image(
    mask: &Image,
    bbox: (u32, u32, u32, u32),
    width: u32,
    height: u32,
) -> Result<Vec<bool>, ImageError> {
    box_in_image(bbox, width, height)?;
    let local = mask_bools(mask)?;
    let (bx, by, bw, bh) = bbox;
    if (mask.width, mask.height) != (bw, bh) {
        return Err(ImageError::Size {
            width: mask.width,
            height: mask.height,
            step: mask.step,
            need: bw as usize * bh as usize,
            have: local.len(),
        });
    }
    let mut full = vec![false; (width as usize) * (height as usize)];
    for r in 0..bh {
        for c in 0..bw {
            let (u, v) = (bx + c, by + r);
            if u < width && v < height && local[(r * bw + c) as usize] {
                full[(v * width + u) as usize] = true;
            }
        }
    }
    Ok(full)
}

/// Booleans as a mono8 mask image (255 = set).
pub fn mask_image(header: Header, width: u32, height: u32, mask: &[bool]) -> Image {
    Image {
        header,
        height,
        width,
        encoding: "mono8".into(),
        is_bigendian: 0,
        step: width,
        data: mask.iter().map(|m| if *m { 255 } else { 0 }).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn img(enc: &str, w: u32, h: u32, step: u32, data: Vec<u8>) -> Image {
        Image {
            encoding: enc.into(),
            width: w,
            height: h,
            step,
            data,
            ..Default::default()
        }
    }

    #[test]
    fn depth_in_both_encodings_with_row_padding() {
        let mut data = Vec::new();
        for v in [0.5f32, f32::NAN, 1.25, -1.0] {
            data.extend(v.to_le_bytes());
        }
        let d = depth_metres(&img("32FC1", 2, 2, 8, data)).unwrap();
        assert_eq!(d, vec![0.5, 0.0, 1.25, 0.0]);
        // 16UC1 with one byte of padding per row
        let d = depth_metres(&img("16UC1", 1, 2, 3, vec![0xE8, 0x03, 0, 0xD0, 0x07, 0])).unwrap();
        assert_eq!(d, vec![1.0, 2.0]);
    }

    #[test]
    fn colour_and_masks_round_trip() {
        assert_eq!(
            rgb_bytes(&img("bgr8", 1, 1, 3, vec![1, 2, 3])).unwrap(),
            vec![3, 2, 1]
        );
        let m = mask_image(Header::default(), 2, 1, &[true, false]);
        assert_eq!(mask_bools(&m).unwrap(), vec![true, false]);
    }

    #[test]
    fn boxes_outside_the_image_are_refused_without_overflow() {
        assert!(box_in_image((0, 0, 640, 480), 640, 480).is_ok());
        for b in [
            (u32::MAX, 0, 2, 2),
            (0, u32::MAX, 2, 2),
            (1, 1, u32::MAX, 1),
            (600, 0, 41, 10),
            (0, 0, 0, 10),
            (10, 470, 5, 11),
        ] {
            assert!(
                matches!(
                    box_in_image(b, 640, 480),
                    Err(ImageError::BoxOutside { .. })
                ),
                "{b:?}"
            );
        }
        // a crafted mask box: an error, not an overflow panic
        let m = mask_image(Header::default(), 2, 2, &[true; 4]);
        assert!(matches!(
            mask_in_image(&m, (u32::MAX - 1, 0, 2, 2), 640, 480),
            Err(ImageError::BoxOutside { .. })
        ));
        let big = mask_image(Header::default(), 1, 1, &[true]);
        assert!(mask_in_image(&big, (0, 0, 65536, 65536), 640, 480).is_err());
    }

    #[test]
    fn a_layout_past_usize_max_is_refused_without_overflow() {
        for enc in ["rgb8", "32FC1"] {
            let i = img(enc, u32::MAX, u32::MAX, u32::MAX, vec![0; 16]);
            let e = if enc == "rgb8" {
                rgb_bytes(&i).unwrap_err()
            } else {
                depth_metres(&i).unwrap_err()
            };
            assert!(matches!(e, ImageError::Size { have: 16, .. }), "{e}");
        }
    }

    #[test]
    fn bad_images_are_refused() {
        assert!(matches!(
            depth_metres(&img("rgb8", 1, 1, 3, vec![0; 3])),
            Err(ImageError::Encoding { .. })
        ));
        assert!(matches!(
            depth_metres(&img("32FC1", 2, 2, 8, vec![0; 10])),
            Err(ImageError::Size { .. })
        ));
        assert!(matches!(
            rgb_bytes(&img("rgb8", 4, 1, 2, vec![0; 12])),
            Err(ImageError::Size { .. })
        ));
    }
}
