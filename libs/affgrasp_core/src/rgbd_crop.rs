//! Pixel boxes, and square RGB(-D) crops around one (a detector's proposal, a segmenter's object), resized to a model's input size, and the mapping back
//! to full-image pixels (to paste per-crop masks into full-image masks).
//!
//! Pixel coordinates are pixel centres (pixel (i, j) covers i - 0.5 .. i + 0.5). A crop window is
//! a square of `side` source pixels whose top-left pixel edge is at (`x0`, `y0`); it may reach past
//! the image border, where the crop is padded.

// `!(x > 0.0)` is meant: a NaN parameter must fail validation too.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

/// An axis-aligned pixel rectangle: columns `x .. x + w`, rows `y .. y + h`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct PixelBox {
    pub x: u32,
    pub y: u32,
    pub w: u32,
    pub h: u32,
}

impl PixelBox {
    pub fn area(&self) -> u64 {
        u64::from(self.w) * u64::from(self.h)
    }

    pub fn contains(&self, u: u32, v: u32) -> bool {
        u >= self.x && v >= self.y && u < self.x + self.w && v < self.y + self.h
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CropParams {
    /// Output side (pixels), e.g. 224 for the segmenter.
    pub size: u32,
    /// Context added on each side, as a fraction of the bounding box's longer side.
    pub margin: f64,
    /// Smallest source window side (pixels), so tiny objects are not blown up without context.
    pub min_side: u32,
    /// RGB value of pixels outside the image.
    pub pad_rgb: [u8; 3],
}

impl Default for CropParams {
    fn default() -> Self {
        CropParams {
            size: 224,
            margin: 0.15,
            min_side: 48,
            pad_rgb: [0, 0, 0],
        }
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CropError {
    #[error("{what} has {got} values, expected {expected} for {width}x{height}")]
    Size {
        what: &'static str,
        got: usize,
        expected: usize,
        width: u32,
        height: u32,
    },
    #[error("bounding box {0:?} is empty or outside the {1}x{2} image")]
    BadBox(PixelBox, u32, u32),
    #[error("crop size must be positive and margin non-negative")]
    InvalidParams,
}

/// Where a crop came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CropWindow {
    pub x0: i64,
    pub y0: i64,
    /// Source side (pixels).
    pub side: u32,
    /// Output side (pixels).
    pub size: u32,
    pub image_width: u32,
    pub image_height: u32,
}

impl CropWindow {
    /// The square window around `bbox`: margin added, at least `min_side`, shifted to stay inside
    /// the image where it fits.
    pub fn around(
        bbox: PixelBox,
        image_width: u32,
        image_height: u32,
        params: &CropParams,
    ) -> Result<Self, CropError> {
        if params.size == 0 || !(params.margin >= 0.0) {
            return Err(CropError::InvalidParams);
        }
        if bbox.w == 0 || bbox.h == 0 || bbox.x >= image_width || bbox.y >= image_height {
            return Err(CropError::BadBox(bbox, image_width, image_height));
        }
        let long = f64::from(bbox.w.max(bbox.h));
        let side = ((long * (1.0 + 2.0 * params.margin)).ceil() as u32).max(params.min_side);
        let fit = |start: i64, extent: u32| -> i64 {
            if side <= extent {
                start.clamp(0, i64::from(extent - side))
            } else {
                // larger than the image: centred on it, padded on both sides
                -(i64::from(side - extent) / 2)
            }
        };
        let cx2 = 2 * i64::from(bbox.x) + i64::from(bbox.w);
        let cy2 = 2 * i64::from(bbox.y) + i64::from(bbox.h);
        let x0 = fit((cx2 - i64::from(side)) / 2, image_width);
        let y0 = fit((cy2 - i64::from(side)) / 2, image_height);
        Ok(CropWindow {
            x0,
            y0,
            side,
            size: params.size,
            image_width,
            image_height,
        })
    }

    fn scale(&self) -> f64 {
        f64::from(self.side) / f64::from(self.size)
    }

    /// Full-image coordinates of crop pixel coordinates (both pixel centres).
    pub fn crop_to_image(&self, cu: f64, cv: f64) -> (f64, f64) {
        let s = self.scale();
        (
            self.x0 as f64 + (cu + 0.5) * s - 0.5,
            self.y0 as f64 + (cv + 0.5) * s - 0.5,
        )
    }

    /// Crop coordinates of full-image coordinates.
    pub fn image_to_crop(&self, u: f64, v: f64) -> (f64, f64) {
        let s = self.scale();
        (
            (u + 0.5 - self.x0 as f64) / s - 0.5,
            (v + 0.5 - self.y0 as f64) / s - 0.5,
        )
    }

    /// The part of the window inside the image.
    pub fn visible(&self) -> Option<PixelBox> {
        let x0 = self.x0.max(0);
        let y0 = self.y0.max(0);
        let x1 = (self.x0 + i64::from(self.side)).min(i64::from(self.image_width));
        let y1 = (self.y0 + i64::from(self.side)).min(i64::from(self.image_height));
        (x1 > x0 && y1 > y0).then(|| PixelBox {
            x: x0 as u32,
            y: y0 as u32,
            w: (x1 - x0) as u32,
            h: (y1 - y0) as u32,
        })
    }

    /// Writes a `size x size` per-crop map into the full-image map `full` (nearest sample), over
    /// the window's visible part; pixels outside the window are left as they are.
    pub fn paste<T: Copy>(&self, crop: &[T], full: &mut [T]) -> Result<(), CropError> {
        let n = (self.size as usize) * (self.size as usize);
        if crop.len() != n {
            return Err(CropError::Size {
                what: "crop map",
                got: crop.len(),
                expected: n,
                width: self.size,
                height: self.size,
            });
        }
        let full_n = (self.image_width as usize) * (self.image_height as usize);
        if full.len() != full_n {
            return Err(CropError::Size {
                what: "full-image map",
                got: full.len(),
                expected: full_n,
                width: self.image_width,
                height: self.image_height,
            });
        }
        let Some(vis) = self.visible() else {
            return Ok(());
        };
        let last = f64::from(self.size - 1);
        for v in vis.y..vis.y + vis.h {
            for u in vis.x..vis.x + vis.w {
                let (cu, cv) = self.image_to_crop(f64::from(u), f64::from(v));
                let (cu, cv) = (cu.round().clamp(0.0, last), cv.round().clamp(0.0, last));
                full[(v * self.image_width + u) as usize] =
                    crop[(cv as usize) * (self.size as usize) + cu as usize];
            }
        }
        Ok(())
    }
}

/// A resized crop: `rgb` is `size * size * 3` (row-major, RGB), `depth` (when asked for) is
/// `size * size` metres, nearest-sampled so that edges do not blend depths (0 = none / padding).
#[derive(Debug, Clone, PartialEq)]
pub struct Crop {
    pub window: CropWindow,
    pub rgb: Vec<u8>,
    pub depth: Option<Vec<f32>>,
}

/// Cut the square crop around `bbox` out of a `width x height` RGB8 image (and depth image),
/// resized to `params.size` (bilinear for colour).
pub fn crop_rgbd(
    rgb: &[u8],
    depth: Option<&[f32]>,
    width: u32,
    height: u32,
    bbox: PixelBox,
    params: &CropParams,
) -> Result<Crop, CropError> {
    let n = (width as usize) * (height as usize);
    if rgb.len() != 3 * n {
        return Err(CropError::Size {
            what: "rgb image",
            got: rgb.len(),
            expected: 3 * n,
            width,
            height,
        });
    }
    if let Some(d) = depth {
        if d.len() != n {
            return Err(CropError::Size {
                what: "depth image",
                got: d.len(),
                expected: n,
                width,
                height,
            });
        }
    }
    let win = CropWindow::around(bbox, width, height, params)?;
    let size = params.size as usize;
    let mut out_rgb = vec![0u8; size * size * 3];
    let mut out_depth = depth.map(|_| vec![0f32; size * size]);
    let (wi, hi) = (i64::from(width), i64::from(height));
    let inside = |x: i64, y: i64| x >= 0 && y >= 0 && x < wi && y < hi;
    let px = |x: i64, y: i64, c: usize| -> f64 {
        if inside(x, y) {
            f64::from(rgb[((y * wi + x) as usize) * 3 + c])
        } else {
            f64::from(params.pad_rgb[c])
        }
    };
    for cv in 0..size {
        for cu in 0..size {
            let (u, v) = win.crop_to_image(cu as f64, cv as f64);
            let (fu, fv) = (u.floor(), v.floor());
            let (au, av) = (u - fu, v - fv);
            let (x, y) = (fu as i64, fv as i64);
            let o = (cv * size + cu) * 3;
            for c in 0..3 {
                let top = px(x, y, c) * (1.0 - au) + px(x + 1, y, c) * au;
                let bot = px(x, y + 1, c) * (1.0 - au) + px(x + 1, y + 1, c) * au;
                out_rgb[o + c] = (top * (1.0 - av) + bot * av).round().clamp(0.0, 255.0) as u8;
            }
            if let (Some(d), Some(od)) = (depth, out_depth.as_mut()) {
                let (nx, ny) = (u.round() as i64, v.round() as i64);
                if inside(nx, ny) {
                    od[cv * size + cu] = d[(ny * wi + nx) as usize];
                }
            }
        }
    }
    Ok(Crop {
        window: win,
        rgb: out_rgb,
        depth: out_depth,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_is_square_with_margin_and_inside_the_image() {
        let p = CropParams::default();
        let w = CropWindow::around(
            PixelBox {
                x: 100,
                y: 50,
                w: 40,
                h: 20,
            },
            640,
            480,
            &p,
        )
        .unwrap();
        assert_eq!(w.side, 52);
        assert_eq!((w.x0, w.y0), (94, 34));
        // near the corner it is shifted inside
        let w = CropWindow::around(
            PixelBox {
                x: 0,
                y: 0,
                w: 100,
                h: 100,
            },
            640,
            480,
            &p,
        )
        .unwrap();
        assert_eq!((w.x0, w.y0, w.side), (0, 0, 130));
        // larger than the image: centred and padded
        let w = CropWindow::around(
            PixelBox {
                x: 0,
                y: 0,
                w: 640,
                h: 480,
            },
            640,
            480,
            &p,
        )
        .unwrap();
        assert!(w.x0 < 0 && w.y0 < 0);
    }

    #[test]
    fn mapping_round_trips() {
        let p = CropParams::default();
        let w = CropWindow::around(
            PixelBox {
                x: 300,
                y: 200,
                w: 60,
                h: 30,
            },
            640,
            480,
            &p,
        )
        .unwrap();
        let (u, v) = w.crop_to_image(17.0, 201.0);
        let (cu, cv) = w.image_to_crop(u, v);
        assert!((cu - 17.0).abs() < 1e-9 && (cv - 201.0).abs() < 1e-9);
        // crop corners map to the window's corner pixels' outer edges
        let (u, _) = w.crop_to_image(-0.5, 0.0);
        assert!((u - (w.x0 as f64 - 0.5)).abs() < 1e-9);
    }

    #[test]
    fn crop_then_paste_recovers_a_rectangle() {
        let (wd, ht) = (640u32, 480u32);
        let mut rgb = vec![0u8; (wd * ht * 3) as usize];
        let mut truth = vec![false; (wd * ht) as usize];
        for v in 200..240 {
            for u in 300..380 {
                let i = (v * wd + u) as usize;
                rgb[3 * i] = 255;
                truth[i] = true;
            }
        }
        let bbox = PixelBox {
            x: 300,
            y: 200,
            w: 80,
            h: 40,
        };
        let crop = crop_rgbd(&rgb, None, wd, ht, bbox, &CropParams::default()).unwrap();
        // a per-crop "mask": red pixels
        let mask: Vec<bool> = crop.rgb.chunks(3).map(|c| c[0] > 127).collect();
        let mut full = vec![false; (wd * ht) as usize];
        crop.window.paste(&mask, &mut full).unwrap();
        let inter = full.iter().zip(&truth).filter(|(a, b)| **a && **b).count();
        let union = full.iter().zip(&truth).filter(|(a, b)| **a || **b).count();
        assert!(inter as f64 / union as f64 > 0.95, "{inter}/{union}");
        assert!(matches!(
            crop_rgbd(&rgb[1..], None, wd, ht, bbox, &CropParams::default()),
            Err(CropError::Size { .. })
        ));
    }
}
