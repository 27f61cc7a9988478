//! The offline segmenter measured best here (README): the object by GrabCut from its box, then
//! its parts split by colour-weighted geodesic distance from the point prompts. Each object pixel
//! goes to the prompt set (positive or negative) it is geodesically nearer to, where a step
//! between neighbouring pixels costs `1 + gamma * |colour difference|`: crossing a colour edge
//! (handle to blade) is expensive, so parts of different colour separate where they meet.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use opencv::prelude::*;

use super::grabcut::GrabCutSegmenter;
use super::{FrameRef, Prompt, PromptSegmenter, SegmentError};
use crate::geometry::{Mask, Pt};

#[derive(Debug, Clone)]
pub struct GeodesicSegmenter {
    pub grabcut: GrabCutSegmenter,
    /// cost per unit of RGB distance (0..441) of one step
    pub gamma: f32,
    cache: Option<(String, [i32; 4], Mask)>,
}

impl Default for GeodesicSegmenter {
    fn default() -> Self {
        Self {
            grabcut: GrabCutSegmenter::default(),
            gamma: 0.5,
            cache: None,
        }
    }
}

/// Geodesic distance over the set pixels of `region` from `seeds`, with step cost
/// `1 + gamma * |rgb(p) - rgb(q)|` between 8-neighbours (diagonals x sqrt 2). `rgb`: w*h*3.
pub fn geodesic_distance(rgb: &[u8], region: &Mask, seeds: &[Pt], gamma: f32) -> Vec<f32> {
    let (w, h) = (region.width, region.height);
    let mut dist = vec![f32::INFINITY; w * h];
    let mut heap = BinaryHeap::new();
    for s in seeds {
        let (x, y) = (s.x.floor() as i64, s.y.floor() as i64);
        if x < 0 || y < 0 || x as usize >= w || y as usize >= h {
            continue;
        }
        let i = y as usize * w + x as usize;
        if region.data[i] != 0 && dist[i] > 0.0 {
            dist[i] = 0.0;
            heap.push(Reverse((0u32, i)));
        }
    }
    let col = |i: usize| {
        [
            rgb[3 * i] as f32,
            rgb[3 * i + 1] as f32,
            rgb[3 * i + 2] as f32,
        ]
    };
    while let Some(Reverse((dq, i))) = heap.pop() {
        let d = f32::from_bits(dq);
        if d > dist[i] {
            continue;
        }
        let (x, y) = ((i % w) as i64, (i / w) as i64);
        let ci = col(i);
        for (dx, dy, step) in [
            (-1, 0, 1.0),
            (1, 0, 1.0),
            (0, -1, 1.0),
            (0, 1, 1.0),
            (-1, -1, 1.414),
            (1, -1, 1.414),
            (-1, 1, 1.414),
            (1, 1, 1.414),
        ] {
            let (nx, ny) = (x + dx, y + dy);
            if nx < 0 || ny < 0 || nx as usize >= w || ny as usize >= h {
                continue;
            }
            let j = ny as usize * w + nx as usize;
            if region.data[j] == 0 {
                continue;
            }
            let cj = col(j);
            let diff =
                ((ci[0] - cj[0]).powi(2) + (ci[1] - cj[1]).powi(2) + (ci[2] - cj[2]).powi(2))
                    .sqrt();
            let nd = d + step * (1.0 + gamma * diff);
            if nd < dist[j] {
                dist[j] = nd;
                // non-negative f32 bit patterns order like the floats
                heap.push(Reverse((nd.to_bits(), j)));
            }
        }
    }
    dist
}

/// Object pixels geodesically nearer to `pos` than to `neg`.
pub fn geodesic_split(rgb: &[u8], object: &Mask, pos: &[Pt], neg: &[Pt], gamma: f32) -> Mask {
    let dp = geodesic_distance(rgb, object, pos, gamma);
    let dn = geodesic_distance(rgb, object, neg, gamma);
    let mut out = Mask::new(object.width, object.height);
    for i in 0..dp.len() {
        out.data[i] = (object.data[i] != 0 && dp[i].is_finite() && dp[i] <= dn[i]) as u8;
    }
    out
}

impl PromptSegmenter for GeodesicSegmenter {
    fn name(&self) -> &str {
        "grabcut+geodesic"
    }

    fn segment(&mut self, frame: &FrameRef<'_>, prompt: &Prompt) -> Result<Mask, SegmentError> {
        if prompt.positive.is_empty() || prompt.boxes.is_none() {
            return self.grabcut.segment(frame, prompt);
        }
        let b = prompt.boxes.expect("checked");
        let bk = [b.x0 as i32, b.y0 as i32, b.x1 as i32, b.y1 as i32];
        let object = match &self.cache {
            Some((k, kb, m)) if k == frame.key && *kb == bk => m.clone(),
            _ => {
                let m = self.grabcut.segment(frame, &Prompt::from_box(b))?;
                self.cache = Some((frame.key.to_string(), bk, m.clone()));
                m
            }
        };
        let img = frame.image;
        let rgb: Vec<u8> = if img.is_continuous() {
            img.data_bytes()?.to_vec()
        } else {
            img.try_clone()?.data_bytes()?.to_vec()
        };
        // points off the object are moved onto it
        let snap = |ps: &[Pt]| {
            ps.iter()
                .filter_map(|p| crate::geometry::snap_to_mask(&object, p))
                .collect::<Vec<_>>()
        };
        let (pos, neg) = (snap(&prompt.positive), snap(&prompt.negative));
        if neg.is_empty() {
            return Ok(object);
        }
        Ok(geodesic_split(&rgb, &object, &pos, &neg, self.gamma))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_follows_the_colour_edge_not_the_midpoint() {
        // a 60 x 5 bar: red for x < 15, blue after; seeds near both ends, the midpoint at x = 30
        let (w, h) = (60, 5);
        let mut rgb = vec![0u8; w * h * 3];
        let mut obj = Mask::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                obj.data[i] = 1;
                let c = if x < 15 { [200, 20, 20] } else { [20, 20, 200] };
                rgb[3 * i..3 * i + 3].copy_from_slice(&c);
            }
        }
        let m = geodesic_split(&rgb, &obj, &[Pt::new(2.5, 2.5)], &[Pt::new(58.5, 2.5)], 0.5);
        for x in 0..w {
            assert_eq!(m.get(x, 2), x < 15, "x = {x}");
        }
        // without colour weight it is the midpoint
        let m = geodesic_split(&rgb, &obj, &[Pt::new(2.5, 2.5)], &[Pt::new(58.5, 2.5)], 0.0);
        assert!(m.get(29, 2) && !m.get(32, 2));
    }

    #[test]
    fn distance_stays_inside_the_region() {
        let mut obj = Mask::new(10, 3);
        for x in 0..10 {
            obj.set(x, 0, true);
        }
        let d = geodesic_distance(&[0; 90], &obj, &[Pt::new(0.5, 0.5)], 1.0);
        assert_eq!(d[9], 9.0);
        assert!(d[10].is_infinite());
    }
}
