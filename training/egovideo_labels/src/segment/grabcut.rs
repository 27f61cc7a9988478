//! The offline segmenter: OpenCV GrabCut on a window around the box, seeded by the prompts.
//!
//! - Box only: GrabCut initialised with the rectangle; the largest connected component is kept.
//! - Box and points: pixels outside the box are background; inside it, each pixel starts as
//!   "probably foreground" when it is nearer to a positive point than to any negative one, else
//!   "probably background"; discs around positive points are sure foreground, around negative
//!   points sure background. The components holding a positive point are kept.

use opencv::core::{Mat, Rect, Scalar, CV_8UC1};
use opencv::imgproc;
use opencv::prelude::*;

use super::{FrameRef, Prompt, PromptSegmenter, SegmentError};
use crate::cvutil::{components_with, mat_to_mask};
use crate::geometry::{BoxPx, Mask, Pt};

#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct GrabCutParams {
    pub iterations: i32,
    /// window around the box, as a fraction of its size, giving GrabCut background to learn from
    pub margin: f32,
    /// radius of the sure discs around point prompts, as a fraction of the box diagonal
    pub seed_radius: f32,
}

impl Default for GrabCutParams {
    fn default() -> Self {
        Self {
            iterations: 4,
            margin: 0.25,
            seed_radius: 0.04,
        }
    }
}

#[derive(Debug, Clone, Default)]
pub struct GrabCutSegmenter {
    pub params: GrabCutParams,
}

impl GrabCutSegmenter {
    pub fn new(params: GrabCutParams) -> Self {
        Self { params }
    }
}

impl PromptSegmenter for GrabCutSegmenter {
    fn name(&self) -> &str {
        "grabcut"
    }

    fn segment(&mut self, frame: &FrameRef<'_>, prompt: &Prompt) -> Result<Mask, SegmentError> {
        let img = frame.image;
        let (w, h) = (img.cols() as usize, img.rows() as usize);
        let bx = match (prompt.boxes, prompt.positive.is_empty()) {
            (Some(b), _) => b.clip(w, h),
            (None, false) => {
                // a box around the points, grown: GrabCut needs a region
                let xs = prompt.positive.iter().map(|p| p.x);
                let ys = prompt.positive.iter().map(|p| p.y);
                let (x0, x1) = (
                    xs.clone().fold(f32::MAX, f32::min),
                    xs.fold(f32::MIN, f32::max),
                );
                let (y0, y1) = (
                    ys.clone().fold(f32::MAX, f32::min),
                    ys.fold(f32::MIN, f32::max),
                );
                BoxPx::new(x0 - 20.0, y0 - 20.0, x1 + 20.0, y1 + 20.0).clip(w, h)
            }
            (None, true) => return Err(SegmentError::EmptyPrompt),
        };
        if bx.width() < 2.0 || bx.height() < 2.0 {
            return Ok(Mask::new(w, h));
        }
        let win = bx.expand(self.params.margin);
        let (wx0, wy0, wx1, wy1) = win.pixel_range(w, h);
        let roi = Rect::new(
            wx0 as i32,
            wy0 as i32,
            (wx1 - wx0) as i32,
            (wy1 - wy0) as i32,
        );
        let sub = Mat::roi(img, roi)?.try_clone()?;
        let local = BoxPx::new(
            bx.x0 - wx0 as f32,
            bx.y0 - wy0 as f32,
            bx.x1 - wx0 as f32,
            bx.y1 - wy0 as f32,
        );
        let shift = |p: &Pt| Pt::new(p.x - wx0 as f32, p.y - wy0 as f32);
        let pos: Vec<Pt> = prompt.positive.iter().map(shift).collect();
        let neg: Vec<Pt> = prompt.negative.iter().map(shift).collect();
        let mut mask =
            Mat::new_rows_cols_with_default(roi.height, roi.width, CV_8UC1, Scalar::all(0.0))?;
        let mut bgd = Mat::default();
        let mut fgd = Mat::default();
        let local_mask = if pos.is_empty() {
            let r = Rect::new(
                local.x0.floor() as i32,
                local.y0.floor() as i32,
                (local.width().round() as i32).max(1),
                (local.height().round() as i32).max(1),
            );
            imgproc::grab_cut(
                &sub,
                &mut mask,
                r,
                &mut bgd,
                &mut fgd,
                self.params.iterations,
                imgproc::GC_INIT_WITH_RECT,
            )?;
            let m = fg_of(&mask)?;
            components_with(&m, &[])?
        } else {
            let rad = (self.params.seed_radius * (bx.width().hypot(bx.height()))).max(2.0);
            let (lx0, ly0, lx1, ly1) = local.pixel_range(roi.width as usize, roi.height as usize);
            for y in ly0..ly1 {
                for x in lx0..lx1 {
                    let p = Pt::new(x as f32 + 0.5, y as f32 + 0.5);
                    let dp = pos.iter().map(|q| q.dist2(&p)).fold(f32::MAX, f32::min);
                    let dn = neg.iter().map(|q| q.dist2(&p)).fold(f32::MAX, f32::min);
                    let v = if dp <= rad * rad {
                        imgproc::GC_FGD
                    } else if dn <= rad * rad {
                        imgproc::GC_BGD
                    } else if dp < dn {
                        imgproc::GC_PR_FGD
                    } else {
                        imgproc::GC_PR_BGD
                    };
                    *mask.at_2d_mut::<u8>(y as i32, x as i32)? = v as u8;
                }
            }
            imgproc::grab_cut(
                &sub,
                &mut mask,
                Rect::default(),
                &mut bgd,
                &mut fgd,
                self.params.iterations,
                imgproc::GC_INIT_WITH_MASK,
            )?;
            let m = fg_of(&mask)?;
            components_with(&m, &pos)?
        };
        let mut out = Mask::new(w, h);
        for y in 0..local_mask.height {
            for x in 0..local_mask.width {
                if local_mask.get(x, y) {
                    out.set(x + wx0, y + wy0, true);
                }
            }
        }
        Ok(out)
    }
}

/// Sure or probable foreground of a GrabCut label matrix.
fn fg_of(mask: &Mat) -> opencv::Result<Mask> {
    let mut m = mat_to_mask(mask)?;
    let raw = mask.data_bytes()?;
    for (v, r) in m.data.iter_mut().zip(raw) {
        *v = (*r as i32 == imgproc::GC_FGD || *r as i32 == imgproc::GC_PR_FGD) as u8;
    }
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::CV_8UC3;

    /// Grey noisy background with a red bar and a blue bar touching end to end.
    fn scene() -> Mat {
        let mut m = Mat::new_rows_cols_with_default(
            120,
            200,
            CV_8UC3,
            Scalar::new(120.0, 130.0, 125.0, 0.0),
        )
        .unwrap();
        for y in 0..120 {
            for x in 0..200 {
                let n = ((x * 7919 + y * 104729) % 23) as u8;
                let px = m.at_2d_mut::<opencv::core::Vec3b>(y, x).unwrap();
                px[0] = px[0].saturating_add(n);
            }
        }
        imgproc::rectangle(
            &mut m,
            Rect::new(40, 50, 60, 20),
            Scalar::new(30.0, 30.0, 220.0, 0.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        imgproc::rectangle(
            &mut m,
            Rect::new(100, 50, 60, 20),
            Scalar::new(220.0, 60.0, 30.0, 0.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        m
    }

    fn rect(x0: usize, y0: usize, x1: usize, y1: usize) -> Mask {
        let mut m = Mask::new(200, 120);
        for y in y0..y1 {
            for x in x0..x1 {
                m.set(x, y, true);
            }
        }
        m
    }

    fn jaccard(a: &Mask, b: &Mask) -> f32 {
        let i = a.and(b).area() as f32;
        i / (a.area() as f32 + b.area() as f32 - i)
    }

    #[test]
    fn box_prompt_segments_the_object() {
        let img = scene();
        let mut s = GrabCutSegmenter::default();
        let m = s
            .segment(
                &FrameRef {
                    key: "a",
                    image: &img,
                },
                &Prompt::from_box(BoxPx::new(35.0, 45.0, 165.0, 75.0)),
            )
            .unwrap();
        let j = jaccard(&m, &rect(40, 50, 160, 70));
        assert!(j > 0.85, "IoU {j}");
    }

    #[test]
    fn point_prompts_split_the_parts() {
        let img = scene();
        let mut s = GrabCutSegmenter::default();
        let f = FrameRef {
            key: "a",
            image: &img,
        };
        let b = BoxPx::new(35.0, 45.0, 165.0, 75.0);
        let red = s
            .segment(
                &f,
                &Prompt::points(b, vec![Pt::new(60.0, 60.0)], vec![Pt::new(140.0, 60.0)]),
            )
            .unwrap();
        let blue = s
            .segment(
                &f,
                &Prompt::points(b, vec![Pt::new(140.0, 60.0)], vec![Pt::new(60.0, 60.0)]),
            )
            .unwrap();
        assert!(
            jaccard(&red, &rect(40, 50, 100, 70)) > 0.8,
            "{}",
            jaccard(&red, &rect(40, 50, 100, 70))
        );
        assert!(
            jaccard(&blue, &rect(100, 50, 160, 70)) > 0.8,
            "{}",
            jaccard(&blue, &rect(100, 50, 160, 70))
        );
        assert!(s.segment(&f, &Prompt::default()).is_err());
    }
}
