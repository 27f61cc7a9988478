//! ORB features between two frames: the homography of the paper's graspable-point projection
//! (RANSAC, rejected when it is degenerate) and a local similarity transform between two object
//! boxes (the stand-in for the paper's foundation-feature correspondence).

use opencv::calib3d;
use opencv::core::{DMatch, KeyPoint, Mat, Point2f, Vector, NORM_HAMMING};
use opencv::features2d::{BFMatcher, ORB_ScoreType, ORB};
use opencv::imgproc;
use opencv::prelude::*;

use crate::cvutil::mask_to_mat;
use crate::geometry::{BoxPx, Mask, Pt};

#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct HomographyParams {
    pub features: i32,
    /// Lowe ratio for the nearest/second-nearest descriptor distance
    pub ratio: f32,
    pub ransac_px: f64,
    pub min_inliers: usize,
    pub min_inlier_ratio: f32,
    /// allowed range of the determinant of the affine part (area scale between the frames)
    pub det_range: (f64, f64),
    /// largest perspective coefficient |h31|, |h32| (per pixel)
    pub max_perspective: f64,
}

impl Default for HomographyParams {
    fn default() -> Self {
        Self {
            features: 1500,
            ratio: 0.8,
            ransac_px: 3.0,
            min_inliers: 15,
            min_inlier_ratio: 0.25,
            det_range: (0.5, 2.0),
            max_perspective: 0.002,
        }
    }
}

/// Why a homography was not accepted (the report counts these).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Reject {
    #[error("too few features ({0})")]
    TooFewFeatures(usize),
    #[error("too few matches ({0})")]
    TooFewMatches(usize),
    #[error("too few RANSAC inliers ({inliers} of {matches})")]
    TooFewInliers { inliers: usize, matches: usize },
    #[error("degenerate: {0}")]
    Degenerate(String),
    #[error("OpenCV: {0}")]
    OpenCv(String),
}

impl From<opencv::Error> for Reject {
    fn from(e: opencv::Error) -> Self {
        Reject::OpenCv(e.to_string())
    }
}

impl Reject {
    /// A short key for the report.
    pub fn key(&self) -> &'static str {
        match self {
            Reject::TooFewFeatures(_) => "too few features",
            Reject::TooFewMatches(_) => "too few matches",
            Reject::TooFewInliers { .. } => "too few inliers",
            Reject::Degenerate(_) => "degenerate",
            Reject::OpenCv(_) => "opencv error",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Homography {
    pub h: [[f64; 3]; 3],
    pub inliers: usize,
}

impl Homography {
    pub fn apply(&self, p: &Pt) -> Pt {
        let h = &self.h;
        let (x, y) = (p.x as f64, p.y as f64);
        let w = h[2][0] * x + h[2][1] * y + h[2][2];
        Pt::new(
            ((h[0][0] * x + h[0][1] * y + h[0][2]) / w) as f32,
            ((h[1][0] * x + h[1][1] * y + h[1][2]) / w) as f32,
        )
    }
}

/// Degeneracy checks on a homography normalised so h33 = 1, for frames of size `w x h`: area scale
/// in range, small perspective terms, and the frame's corners mapped to a convex quadrilateral
/// with the same orientation.
pub fn check_homography(
    h: &[[f64; 3]; 3],
    w: usize,
    hgt: usize,
    p: &HomographyParams,
) -> Result<(), Reject> {
    if !h.iter().flatten().all(|v| v.is_finite()) || h[2][2].abs() < 1e-12 {
        return Err(Reject::Degenerate("not finite".into()));
    }
    let det = h[0][0] * h[1][1] - h[0][1] * h[1][0];
    if !(p.det_range.0..=p.det_range.1).contains(&det) {
        return Err(Reject::Degenerate(format!(
            "area scale {det:.3} outside {:?}",
            p.det_range
        )));
    }
    if h[2][0].abs() > p.max_perspective || h[2][1].abs() > p.max_perspective {
        return Err(Reject::Degenerate(format!(
            "perspective terms {:.2e}, {:.2e}",
            h[2][0], h[2][1]
        )));
    }
    let hm = Homography { h: *h, inliers: 0 };
    let (wf, hf) = (w as f32, hgt as f32);
    let c: Vec<Pt> = [(0.0, 0.0), (wf, 0.0), (wf, hf), (0.0, hf)]
        .iter()
        .map(|(x, y)| hm.apply(&Pt::new(*x, *y)))
        .collect();
    let mut sign = 0.0f32;
    for i in 0..4 {
        let (a, b, d) = (c[i], c[(i + 1) % 4], c[(i + 2) % 4]);
        let cross = (b.x - a.x) * (d.y - b.y) - (b.y - a.y) * (d.x - b.x);
        if cross <= 0.0 || (sign != 0.0 && cross.signum() != sign) {
            return Err(Reject::Degenerate(
                "frame corners map to a non-convex or flipped quadrilateral".into(),
            ));
        }
        sign = cross.signum();
    }
    Ok(())
}

fn gray(img: &Mat) -> opencv::Result<Mat> {
    let mut g = Mat::default();
    if img.channels() == 1 {
        return Ok(img.clone());
    }
    imgproc::cvt_color_def(img, &mut g, imgproc::COLOR_BGR2GRAY)?;
    Ok(g)
}

struct Features {
    kps: Vector<KeyPoint>,
    desc: Mat,
}

fn orb(img: &Mat, mask: Option<&Mask>, n: i32) -> Result<Features, Reject> {
    let mut det = ORB::create(n, 1.2, 8, 15, 0, 2, ORB_ScoreType::HARRIS_SCORE, 15, 12)?;
    let g = gray(img)?;
    let m = match mask {
        Some(m) => mask_to_mat(m)?,
        None => Mat::default(),
    };
    let mut kps = Vector::<KeyPoint>::new();
    let mut desc = Mat::default();
    det.detect_and_compute(&g, &m, &mut kps, &mut desc, false)?;
    Ok(Features { kps, desc })
}

/// Ratio-test matches a -> b as point pairs.
fn matches(
    a: &Features,
    b: &Features,
    ratio: f32,
) -> Result<(Vector<Point2f>, Vector<Point2f>), Reject> {
    let mut src = Vector::<Point2f>::new();
    let mut dst = Vector::<Point2f>::new();
    if a.kps.len() < 2 || b.kps.len() < 2 {
        return Ok((src, dst));
    }
    let matcher = BFMatcher::create(NORM_HAMMING, false)?;
    let mut knn = Vector::<Vector<DMatch>>::new();
    matcher.knn_train_match(&a.desc, &b.desc, &mut knn, 2, &Mat::default(), false)?;
    for m in knn.iter() {
        if m.len() < 2 {
            continue;
        }
        let (m0, m1) = (m.get(0)?, m.get(1)?);
        if m0.distance < ratio * m1.distance {
            src.push(a.kps.get(m0.query_idx as usize)?.pt());
            dst.push(b.kps.get(m0.train_idx as usize)?.pt());
        }
    }
    Ok((src, dst))
}

/// The homography taking points of frame `a` to frame `b`, from ORB features outside the
/// excluded regions (the hands: they move between the frames).
pub fn frame_homography(
    a: &Mat,
    b: &Mat,
    exclude_a: &[BoxPx],
    exclude_b: &[BoxPx],
    p: &HomographyParams,
) -> Result<Homography, Reject> {
    let (w, h) = (a.cols() as usize, a.rows() as usize);
    let keep = |ex: &[BoxPx], w: usize, h: usize| {
        let mut m = Mask {
            width: w,
            height: h,
            data: vec![1; w * h],
        };
        for b in ex {
            let (x0, y0, x1, y1) = b.pixel_range(w, h);
            for y in y0..y1 {
                for x in x0..x1 {
                    m.set(x, y, false);
                }
            }
        }
        m
    };
    let fa = orb(a, Some(&keep(exclude_a, w, h)), p.features)?;
    let fb = orb(
        b,
        Some(&keep(exclude_b, b.cols() as usize, b.rows() as usize)),
        p.features,
    )?;
    let nf = fa.kps.len().min(fb.kps.len());
    if nf < p.min_inliers {
        return Err(Reject::TooFewFeatures(nf));
    }
    let (src, dst) = matches(&fa, &fb, p.ratio)?;
    if src.len() < p.min_inliers.max(4) {
        return Err(Reject::TooFewMatches(src.len()));
    }
    let mut inl = Mat::default();
    let hm = calib3d::find_homography(&src, &dst, &mut inl, calib3d::RANSAC, p.ransac_px)?;
    if hm.empty() {
        return Err(Reject::Degenerate("RANSAC found no model".into()));
    }
    let inliers = opencv::core::count_non_zero(&inl)? as usize;
    if inliers < p.min_inliers || (inliers as f32) < p.min_inlier_ratio * src.len() as f32 {
        return Err(Reject::TooFewInliers {
            inliers,
            matches: src.len(),
        });
    }
    let mut hh = [[0.0f64; 3]; 3];
    for (r, row) in hh.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = *hm.at_2d::<f64>(r as i32, c as i32)?;
        }
    }
    let s = hh[2][2];
    for row in hh.iter_mut() {
        for v in row.iter_mut() {
            *v /= s;
        }
    }
    check_homography(&hh, w, h, p)?;
    Ok(Homography { h: hh, inliers })
}

/// Maps `pt` from the object in box `box_a` of frame `a` to the same object in box `box_b` of
/// frame `b` with a similarity transform fitted by RANSAC to ORB matches inside the two boxes;
/// `None` when fewer than `min_inliers` matches agree.
pub fn box_correspondence(
    a: &Mat,
    box_a: &BoxPx,
    b: &Mat,
    box_b: &BoxPx,
    pt: &Pt,
    min_inliers: usize,
) -> Result<Option<Pt>, Reject> {
    let region = |img: &Mat, bx: &BoxPx| {
        let (w, h) = (img.cols() as usize, img.rows() as usize);
        let mut m = Mask::new(w, h);
        let (x0, y0, x1, y1) = bx.expand(0.05).pixel_range(w, h);
        for y in y0..y1 {
            for x in x0..x1 {
                m.set(x, y, true);
            }
        }
        m
    };
    let fa = orb(a, Some(&region(a, box_a)), 500)?;
    let fb = orb(b, Some(&region(b, box_b)), 500)?;
    let (src, dst) = matches(&fa, &fb, 0.85)?;
    if src.len() < min_inliers.max(3) {
        return Ok(None);
    }
    let mut inl = Mat::default();
    let t = calib3d::estimate_affine_partial_2d(
        &src,
        &dst,
        &mut inl,
        calib3d::RANSAC,
        4.0,
        2000,
        0.99,
        10,
    )?;
    if t.empty() || (opencv::core::count_non_zero(&inl)? as usize) < min_inliers {
        return Ok(None);
    }
    let g = |r: i32, c: i32| t.at_2d::<f64>(r, c).copied();
    let (x, y) = (pt.x as f64, pt.y as f64);
    let q = Pt::new(
        (g(0, 0)? * x + g(0, 1)? * y + g(0, 2)?) as f32,
        (g(1, 0)? * x + g(1, 1)? * y + g(1, 2)?) as f32,
    );
    Ok(box_b.expand(0.05).contains(&q).then_some(q))
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{Scalar, CV_8UC3};

    /// A random-blocks texture, and the same texture shifted by (dx, dy).
    fn textured(w: i32, h: i32, dx: i32, dy: i32) -> Mat {
        let mut m = Mat::new_rows_cols_with_default(h, w, CV_8UC3, Scalar::all(0.0)).unwrap();
        let mut s: u32 = 12345;
        let mut rnd = || {
            s = s.wrapping_mul(1664525).wrapping_add(1013904223);
            s >> 8
        };
        for _ in 0..400 {
            let (x, y) = ((rnd() % 700) as i32 - 30, (rnd() % 400) as i32 - 30);
            let (bw, bh) = (4 + (rnd() % 20) as i32, 4 + (rnd() % 20) as i32);
            let c = Scalar::new(
                (rnd() % 256) as f64,
                (rnd() % 256) as f64,
                (rnd() % 256) as f64,
                0.0,
            );
            let r = opencv::core::Rect::new(x + dx, y + dy, bw, bh);
            imgproc::rectangle(&mut m, r, c, -1, imgproc::LINE_8, 0).unwrap();
        }
        m
    }

    #[test]
    fn recovers_a_shift_and_projects_a_point() {
        let a = textured(640, 360, 0, 0);
        let b = textured(640, 360, 7, -4);
        let h = frame_homography(&a, &b, &[], &[], &HomographyParams::default()).unwrap();
        let q = h.apply(&Pt::new(300.0, 200.0));
        assert!(
            (q.x - 307.0).abs() < 1.5 && (q.y - 196.0).abs() < 1.5,
            "{q:?}"
        );
    }

    #[test]
    fn a_blank_frame_is_rejected() {
        let a = Mat::new_rows_cols_with_default(360, 640, CV_8UC3, Scalar::all(90.0)).unwrap();
        let e = frame_homography(&a, &a, &[], &[], &HomographyParams::default()).unwrap_err();
        assert_eq!(e, Reject::TooFewFeatures(0));
    }

    #[test]
    fn degenerate_homographies_are_rejected() {
        let p = HomographyParams::default();
        let id = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert!(check_homography(&id, 640, 360, &p).is_ok());
        let squash = [[0.1, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert!(matches!(
            check_homography(&squash, 640, 360, &p),
            Err(Reject::Degenerate(_))
        ));
        let flip = [[-1.0, 0.0, 640.0], [0.0, -1.0, 360.0], [0.0, 0.0, 1.0]];
        assert!(
            check_homography(&flip, 640, 360, &p).is_ok(),
            "a 180 degree turn keeps orientation"
        );
        let mirror = [[-1.0, 0.0, 640.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert!(check_homography(&mirror, 640, 360, &p).is_err());
        let persp = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.01, 0.0, 1.0]];
        assert!(check_homography(&persp, 640, 360, &p).is_err());
    }
}
