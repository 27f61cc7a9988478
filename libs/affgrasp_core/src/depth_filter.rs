//! Edge-preserving smoothing of a real camera's depth: a median over a window that leaves out
//! readings across a step.
//!
//! A real camera's depth is noisy by millimetres at a metre (2 to 3 mm for an active stereo camera
//! at the cell's range), which is as much as a knife blade lying on the table stands above it.
//! [`median_filter`] replaces each value by the median of the values in the `(2 radius + 1)^2`
//! window around it that lie within `max_step` of it. On a flat surface the median of a 5 x 5
//! window has a quarter of the noise. At a step higher than `max_step` the other side takes no
//! part; at a lower one the side that holds most of the window wins, so a table reading beside a
//! blade stays on the table and the blade's outline stays where it was. Run it on heights above
//! the table rather than on depth: a median is exact on a level surface, and the table is level,
//! while its depth slopes across the image. Values marked invalid (no reading) take no part.

use nalgebra::{Isometry3, Unit, Vector3};
use thiserror::Error;

use crate::camera::PinholeCamera;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthSmoothing {
    /// Window half-size, pixels; 0 leaves the depth as it is.
    pub radius: u32,
    /// Readings further than this from the centre reading are left out of its mean (m).
    pub max_step: f32,
}

impl DepthSmoothing {
    /// No smoothing: an ideal camera's depth.
    pub const OFF: DepthSmoothing = DepthSmoothing {
        radius: 0,
        max_step: 0.015,
    };
}

/// The smoothing for a real camera's depth: 5 x 5 pixels, steps over 1.5 cm kept.
impl Default for DepthSmoothing {
    fn default() -> Self {
        DepthSmoothing {
            radius: 2,
            max_step: 0.015,
        }
    }
}

/// What kind of depth a node receives, so that it can set itself for it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DepthProfile {
    /// Exact depth: the simulator's bare renders (`camera_model: ideal`).
    #[default]
    Ideal,
    /// A real RGB-D camera's: millimetres of noise, holes, a calibration a few millimetres off
    /// (`camera_model: rgbd`, or the camera of a real cell).
    Rgbd,
}

impl DepthProfile {
    /// The smoothing such depth needs.
    pub fn smoothing(self) -> DepthSmoothing {
        match self {
            DepthProfile::Ideal => DepthSmoothing::OFF,
            DepthProfile::Rgbd => DepthSmoothing::default(),
        }
    }
}

#[derive(Debug, Clone, Error, PartialEq)]
pub enum DepthFilterError {
    #[error("depth smoothing radius {0} px is more than 10")]
    Radius(u32),
    #[error("depth smoothing max_step {0} m must be a finite number > 0")]
    Step(f32),
    #[error("{len} depth readings are not a {width}x{height} image")]
    Size { len: usize, width: u32, height: u32 },
}

impl DepthSmoothing {
    pub fn validate(&self) -> Result<(), DepthFilterError> {
        if self.radius > 10 {
            return Err(DepthFilterError::Radius(self.radius));
        }
        if !(self.max_step.is_finite() && self.max_step > 0.0) {
            return Err(DepthFilterError::Step(self.max_step));
        }
        Ok(())
    }
}

/// The median-filtered `values` (row-major `width` x `height`); invalid values stay as they are.
pub fn median_filter(
    values: &[f32],
    valid: &[bool],
    width: u32,
    height: u32,
    s: &DepthSmoothing,
) -> Result<Vec<f32>, DepthFilterError> {
    s.validate()?;
    let (w, h) = (width as usize, height as usize);
    if values.len() != w * h || valid.len() != w * h {
        return Err(DepthFilterError::Size {
            len: values.len().min(valid.len()),
            width,
            height,
        });
    }
    let mut out = values.to_vec();
    if s.radius == 0 {
        return Ok(out);
    }
    let r = s.radius as usize;
    let mut window: Vec<f32> = Vec::with_capacity((2 * r + 1) * (2 * r + 1));
    for v in 0..h {
        let rows = v.saturating_sub(r)..(v + r + 1).min(h);
        for u in 0..w {
            let i = v * w + u;
            if !valid[i] {
                continue;
            }
            let c = values[i];
            let cols = u.saturating_sub(r)..(u + r + 1).min(w);
            window.clear();
            for vv in rows.clone() {
                let row = vv * w;
                window.extend(
                    (row + cols.start..row + cols.end)
                        .filter(|&j| valid[j] && (values[j] - c).abs() <= s.max_step)
                        .map(|j| values[j]),
                );
            }
            // never empty: the centre counts
            let mid = window.len() / 2;
            let (_, m, _) = window.select_nth_unstable_by(mid, f32::total_cmp);
            out[i] = *m;
        }
    }
    Ok(out)
}

/// The depth image whose points sit at the median height of their neighbours above the plane
/// `normal . p + offset = 0` (base frame; `camera_in_base` is the optical frame's pose): each
/// reading moves along its pixel's ray. Readings whose ray runs within 6 degrees of the plane
/// keep their value, and 0 (no reading) stays 0.
pub fn smooth_depth_over_plane(
    depth: &[f32],
    camera: &PinholeCamera,
    camera_in_base: &Isometry3<f64>,
    normal: &Unit<Vector3<f64>>,
    offset: f64,
    s: &DepthSmoothing,
) -> Result<Vec<f32>, DepthFilterError> {
    let (w, h) = (camera.width as usize, camera.height as usize);
    if depth.len() != w * h {
        return Err(DepthFilterError::Size {
            len: depth.len(),
            width: camera.width,
            height: camera.height,
        });
    }
    s.validate()?;
    if s.radius == 0 {
        return Ok(depth.to_vec());
    }
    // per pixel, the height of the camera and the height gained per metre of depth
    let n_cam = camera_in_base.rotation.inverse() * normal.into_inner();
    let origin_height = (normal.dot(&camera_in_base.translation.vector) + offset) as f32;
    let min_sin = 6f64.to_radians().sin();
    let mut rise = vec![0.0f32; w * h];
    let mut valid = vec![false; w * h];
    let mut heights = vec![0.0f32; w * h];
    for v in 0..h {
        for u in 0..w {
            let i = v * w + u;
            let d = depth[i];
            let ray = camera.deproject(u as f64, v as f64, 1.0).coords; // per metre of depth
            let k = n_cam.dot(&ray);
            if d > 0.0 && d.is_finite() && k.abs() >= min_sin * ray.norm() {
                rise[i] = k as f32;
                valid[i] = true;
                heights[i] = origin_height + rise[i] * d;
            }
        }
    }
    let smoothed = median_filter(&heights, &valid, camera.width, camera.height, s)?;
    Ok((0..w * h)
        .map(|i| {
            if valid[i] {
                (smoothed[i] - origin_height) / rise[i]
            } else {
                depth[i]
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic noise in [-1, 1].
    fn noise(i: usize) -> f32 {
        let x = (i as u64)
            .wrapping_mul(0x9E37_79B9_7F4A_7C15)
            .rotate_left(17);
        (x % 2001) as f32 / 1000.0 - 1.0
    }

    fn rms(img: &[f32], w: usize, cols: std::ops::Range<usize>, level: f32) -> f32 {
        let vals: Vec<f32> = (2..28)
            .flat_map(|v| cols.clone().map(move |u| img[v * w + u] - level))
            .collect();
        (vals.iter().map(|x| x * x).sum::<f32>() / vals.len() as f32).sqrt()
    }

    #[test]
    fn flat_noise_falls_and_steps_low_or_high_stay_where_they_were() {
        let (w, h) = (60usize, 30usize);
        // heights: the table at 0 with +-3 mm noise, a blade 3 mm high in columns 20..30, a box
        // 3 cm high from column 40, a hole at (5, 5)
        let level = |u: usize| match u {
            20..30 => 0.003,
            40.. => 0.03,
            _ => 0.0,
        };
        let noisy: Vec<f32> = (0..w * h)
            .map(|i| level(i % w) + 0.003 * noise(i))
            .collect();
        let mut valid = vec![true; w * h];
        valid[5 * w + 5] = false;
        let s = DepthSmoothing::default();
        let out = median_filter(&noisy, &valid, w as u32, h as u32, &s).unwrap();
        let (before, after) = (rms(&noisy, w, 2..17, 0.0), rms(&out, w, 2..17, 0.0));
        assert!(after < before / 2.5, "{before} -> {after}");
        assert_eq!(
            out[5 * w + 5],
            noisy[5 * w + 5],
            "an invalid value is left alone"
        );
        // without noise the outlines stay exactly where they are
        let clean: Vec<f32> = (0..w * h).map(|i| level(i % w)).collect();
        let out = median_filter(&clean, &vec![true; w * h], w as u32, h as u32, &s).unwrap();
        assert_eq!(out, clean);
        // with noise, both sides of each step keep their level
        let out = median_filter(&noisy, &valid, w as u32, h as u32, &s).unwrap();
        for (u, want) in [
            (19, 0.0),
            (20, 0.003),
            (29, 0.003),
            (30, 0.0),
            (39, 0.0),
            (40, 0.03),
        ] {
            let col: Vec<f32> = (2..28).map(|v| out[v * w + u]).collect();
            let mean = col.iter().sum::<f32>() / col.len() as f32;
            assert!(
                (mean - want).abs() < 0.0015,
                "column {u}: {mean} not {want}"
            );
        }
    }

    #[test]
    fn depth_over_the_table_is_smoothed_in_height_and_a_blade_keeps_its_outline() {
        // a camera 1 m above the table looking straight down, 40 x 30 px
        let camera = PinholeCamera {
            width: 40,
            height: 30,
            fx: 40.0,
            fy: 40.0,
            cx: 19.5,
            cy: 14.5,
        };
        let down = Isometry3::from_parts(
            nalgebra::Translation3::new(0.0, 0.0, 1.0),
            nalgebra::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        );
        let (w, h) = (40usize, 30usize);
        // the table at 1 m, a blade 3 mm high in columns 10..20, +-3 mm of noise
        let clean: Vec<f32> = (0..w * h)
            .map(|i| {
                if (10..20).contains(&(i % w)) {
                    0.997
                } else {
                    1.0
                }
            })
            .collect();
        let noisy: Vec<f32> = clean
            .iter()
            .enumerate()
            .map(|(i, d)| d + 0.003 * noise(i))
            .collect();
        let s = DepthSmoothing::default();
        let out =
            smooth_depth_over_plane(&noisy, &camera, &down, &Vector3::z_axis(), 0.0, &s).unwrap();
        let err = |img: &[f32]| {
            let e: Vec<f32> = (2..h - 2)
                .flat_map(|v| (2..w - 2).map(move |u| v * w + u))
                .map(|i| img[i] - clean[i])
                .collect();
            (e.iter().map(|x| x * x).sum::<f32>() / e.len() as f32).sqrt()
        };
        assert!(
            err(&out) < err(&noisy) / 2.5,
            "{} -> {}",
            err(&noisy),
            err(&out)
        );
        // and without noise, it changes nothing
        let same =
            smooth_depth_over_plane(&clean, &camera, &down, &Vector3::z_axis(), 0.0, &s).unwrap();
        for (a, b) in same.iter().zip(&clean) {
            assert!((a - b).abs() < 1e-6, "{a} {b}");
        }
    }

    #[test]
    fn radius_zero_is_the_identity_and_bad_settings_are_refused() {
        let d = vec![1.0, 0.0, 2.0, 3.0];
        let valid = vec![true; 4];
        let off = DepthSmoothing {
            radius: 0,
            ..Default::default()
        };
        assert_eq!(median_filter(&d, &valid, 2, 2, &off).unwrap(), d);
        let bad_step = DepthSmoothing {
            max_step: f32::NAN,
            ..Default::default()
        };
        assert!(matches!(
            median_filter(&d, &valid, 2, 2, &bad_step),
            Err(DepthFilterError::Step(_))
        ));
        let big = DepthSmoothing {
            radius: 11,
            ..Default::default()
        };
        assert_eq!(
            median_filter(&d, &valid, 2, 2, &big),
            Err(DepthFilterError::Radius(11))
        );
        assert_eq!(
            median_filter(&d, &valid, 3, 2, &DepthSmoothing::default()),
            Err(DepthFilterError::Size {
                len: 4,
                width: 3,
                height: 2
            })
        );
    }
}
