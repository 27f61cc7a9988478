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

use thiserror::Error;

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

#[derive(Debug, Error, PartialEq)]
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
