//! Conversions between the crate's [`Mask`] and OpenCV matrices, and small OpenCV helpers.

use opencv::core::{Mat, Point, Scalar, Size, BORDER_CONSTANT, CV_8UC1};
use opencv::imgproc;
use opencv::prelude::*;

use crate::geometry::Mask;

pub fn mask_to_mat(m: &Mask) -> opencv::Result<Mat> {
    let mut mat = Mat::new_rows_cols_with_default(
        m.height as i32,
        m.width as i32,
        CV_8UC1,
        Scalar::all(0.0),
    )?;
    mat.data_bytes_mut()?.copy_from_slice(&m.data);
    Ok(mat)
}

/// Any non-zero pixel of a single-channel 8-bit matrix is set.
pub fn mat_to_mask(mat: &Mat) -> opencv::Result<Mask> {
    let (w, h) = (mat.cols() as usize, mat.rows() as usize);
    let cont = if mat.is_continuous() {
        mat.clone()
    } else {
        mat.try_clone()?
    };
    let data = cont.data_bytes()?.iter().map(|&v| (v != 0) as u8).collect();
    Ok(Mask {
        width: w,
        height: h,
        data,
    })
}

/// Erosion with a `(2r+1)` square kernel.
pub fn erode(m: &Mask, r: i32) -> opencv::Result<Mask> {
    if r <= 0 {
        return Ok(m.clone());
    }
    let src = mask_to_mat(m)?;
    let k = imgproc::get_structuring_element(
        imgproc::MORPH_ELLIPSE,
        Size::new(2 * r + 1, 2 * r + 1),
        Point::new(-1, -1),
    )?;
    let mut dst = Mat::default();
    imgproc::erode(
        &src,
        &mut dst,
        &k,
        Point::new(-1, -1),
        1,
        BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    mat_to_mask(&dst)
}

/// The connected components (8-connected) of `m` that contain at least one of `seeds`; all of
/// `m`'s largest component when no seed falls inside it.
pub fn components_with(m: &Mask, seeds: &[crate::geometry::Pt]) -> opencv::Result<Mask> {
    let src = mask_to_mat(m)?;
    let mut labels = Mat::default();
    let mut stats = Mat::default();
    let mut cents = Mat::default();
    let n = imgproc::connected_components_with_stats(
        &src,
        &mut labels,
        &mut stats,
        &mut cents,
        8,
        opencv::core::CV_32S,
    )?;
    if n <= 1 {
        return Ok(m.clone());
    }
    let mut keep = vec![false; n as usize];
    for s in seeds {
        let (x, y) = (s.x.floor() as i32, s.y.floor() as i32);
        if x >= 0 && y >= 0 && x < src.cols() && y < src.rows() {
            let l = *labels.at_2d::<i32>(y, x)?;
            if l > 0 {
                keep[l as usize] = true;
            }
        }
    }
    if !keep.iter().any(|&k| k) {
        let mut best = (0, 0);
        for l in 1..n {
            let a = *stats.at_2d::<i32>(l, imgproc::CC_STAT_AREA)?;
            if a > best.1 {
                best = (l, a);
            }
        }
        keep[best.0 as usize] = true;
    }
    let mut out = Mask::new(m.width, m.height);
    for y in 0..m.height {
        for x in 0..m.width {
            let l = *labels.at_2d::<i32>(y as i32, x as i32)?;
            out.set(x, y, l > 0 && keep[l as usize]);
        }
    }
    Ok(out)
}

pub fn size_of(img: &Mat) -> (usize, usize) {
    (img.cols() as usize, img.rows() as usize)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Pt;

    #[test]
    fn erosion_and_components() {
        let mut m = Mask::new(40, 20);
        for y in 2..18 {
            for x in 2..12 {
                m.set(x, y, true);
            }
            for x in 20..38 {
                m.set(x, y, true);
            }
        }
        let e = erode(&m, 2).unwrap();
        assert!(e.area() < m.area() && e.get(6, 10) && !e.get(2, 2));
        let c = components_with(&m, &[Pt::new(5.0, 5.0)]).unwrap();
        assert!(c.get(5, 5) && !c.get(25, 5));
        let big = components_with(&m, &[]).unwrap();
        assert!(big.get(25, 5) && !big.get(5, 5));
    }
}
