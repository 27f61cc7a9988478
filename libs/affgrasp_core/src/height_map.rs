//! A height map of the scene in the base frame (REP-103: z up), the collision model motions are
//! checked against: for each cell of a grid over the table, the highest point the depth camera
//! saw there. It is built from one depth image, with the points a caller leaves out (the object
//! to be grasped, the arm's own body) and the table itself not in it.
//!
//! What the camera cannot see (below an overhang, the far side of a tall object) is not in it:
//! a cell is as high as its highest seen point.

use nalgebra::{Isometry3, Point3};

use crate::camera::PinholeCamera;

/// The grid: cells of `resolution` m over `min`..`max` (x, y in the base frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridSpec {
    pub min: [f64; 2],
    pub max: [f64; 2],
    pub resolution: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HeightMapError {
    #[error("height map grid {min:?}..{max:?} at {resolution} m: the corners must be finite with min < max, and the resolution a positive number giving at most 4 million cells")]
    BadGrid {
        min: [f64; 2],
        max: [f64; 2],
        resolution: f64,
    },
    #[error("depth image has {got} values, its camera info says {width} x {height}")]
    DepthSize { got: usize, width: u32, height: u32 },
}

/// The points of a depth image (m along the optical axis, row-major; 0 or not finite: no
/// reading) in the base frame, every `stride`-th pixel each way, above `floor` (the table top
/// plus a tolerance).
pub fn depth_points(
    depth: &[f32],
    camera: &PinholeCamera,
    camera_in_base: &Isometry3<f64>,
    stride: usize,
    floor: f64,
) -> Result<Vec<Point3<f64>>, HeightMapError> {
    let (w, h) = (camera.width as usize, camera.height as usize);
    if depth.len() != w * h {
        return Err(HeightMapError::DepthSize {
            got: depth.len(),
            width: camera.width,
            height: camera.height,
        });
    }
    let stride = stride.max(1);
    let mut out = Vec::new();
    for v in (0..h).step_by(stride) {
        for u in (0..w).step_by(stride) {
            let z = depth[v * w + u];
            if !(z > 0.0 && z.is_finite()) {
                continue;
            }
            let p = camera_in_base * camera.deproject(u as f64, v as f64, f64::from(z));
            if p.z > floor {
                out.push(p);
            }
        }
    }
    Ok(out)
}

/// Cells per side of a tile: the map also keeps each tile's highest top, so that a query for
/// what reaches above a height skips the tiles that stay below it.
const TILE: usize = 8;

/// The highest point seen in each cell; `f32::NEG_INFINITY` where none was.
#[derive(Debug, Clone, PartialEq)]
pub struct HeightMap {
    spec: GridSpec,
    nx: usize,
    ny: usize,
    top: Vec<f32>,
    /// the highest top of each TILE x TILE block of cells, row-major, `nx.div_ceil(TILE)` wide
    tile_top: Vec<f32>,
}

impl HeightMap {
    /// An empty map: nothing above the table.
    pub fn new(spec: GridSpec) -> Result<HeightMap, HeightMapError> {
        let bad = || HeightMapError::BadGrid {
            min: spec.min,
            max: spec.max,
            resolution: spec.resolution,
        };
        let finite = spec.min.iter().chain(&spec.max).all(|v| v.is_finite());
        if !(finite && spec.resolution > 0.0 && spec.resolution.is_finite()) {
            return Err(bad());
        }
        let cells = |i: usize| ((spec.max[i] - spec.min[i]) / spec.resolution).ceil();
        let (fx, fy) = (cells(0), cells(1));
        if !(fx >= 1.0 && fy >= 1.0 && fx * fy <= 4e6) {
            return Err(bad());
        }
        let (nx, ny) = (fx as usize, fy as usize);
        Ok(HeightMap {
            spec,
            nx,
            ny,
            top: vec![f32::NEG_INFINITY; nx * ny],
            tile_top: vec![f32::NEG_INFINITY; nx.div_ceil(TILE) * ny.div_ceil(TILE)],
        })
    }

    /// The map of `points` (base frame): each cell as high as the highest point over it.
    pub fn from_points<'a>(
        spec: GridSpec,
        points: impl IntoIterator<Item = &'a Point3<f64>>,
    ) -> Result<HeightMap, HeightMapError> {
        let mut map = HeightMap::new(spec)?;
        for p in points {
            map.add(p);
        }
        Ok(map)
    }

    pub fn spec(&self) -> &GridSpec {
        &self.spec
    }

    fn cell(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let i = ((x - self.spec.min[0]) / self.spec.resolution).floor();
        let j = ((y - self.spec.min[1]) / self.spec.resolution).floor();
        (i >= 0.0 && j >= 0.0 && (i as usize) < self.nx && (j as usize) < self.ny)
            .then_some((i as usize, j as usize))
    }

    /// Raises cell (i, j), and its tile, to `z`.
    fn raise(&mut self, i: usize, j: usize, z: f32) {
        let t = &mut self.top[j * self.nx + i];
        *t = t.max(z);
        let tile = &mut self.tile_top[(j / TILE) * self.nx.div_ceil(TILE) + i / TILE];
        *tile = tile.max(z);
    }

    /// Raises the cell under `p` to `p.z` (points outside the grid are not kept).
    pub fn add(&mut self, p: &Point3<f64>) {
        if let Some((i, j)) = self.cell(p.x, p.y) {
            self.raise(i, j, p.z as f32);
        }
    }

    /// Raises every cell that overlaps the rectangle `lo`..`hi` to `z`: a box standing there.
    pub fn add_box(&mut self, lo: [f64; 2], hi: [f64; 2], z: f64) {
        let (xs, ys) = self.ranges(lo, hi);
        for j in ys {
            for i in xs.clone() {
                self.raise(i, j, z as f32);
            }
        }
    }

    /// The cells that overlap the rectangle `lo`..`hi`, clipped to the grid.
    fn cells_in(&self, lo: [f64; 2], hi: [f64; 2]) -> impl Iterator<Item = (usize, usize)> {
        let (xs, ys) = self.ranges(lo, hi);
        ys.flat_map(move |j| xs.clone().map(move |i| (i, j)))
    }

    /// The column and row ranges of the cells that overlap the rectangle `lo`..`hi`.
    fn ranges(
        &self,
        lo: [f64; 2],
        hi: [f64; 2],
    ) -> (std::ops::Range<usize>, std::ops::Range<usize>) {
        let r = self.spec.resolution;
        let range = |a: usize, lo: f64, hi: f64, n: usize| {
            let first = ((lo - self.spec.min[a]) / r).floor();
            let last = ((hi - self.spec.min[a]) / r).floor();
            if first.is_nan() || last.is_nan() || last < first || last < 0.0 || first >= n as f64 {
                0..0
            } else {
                let (first, last) = (first.max(0.0), last.min(n as f64 - 1.0));
                first as usize..last as usize + 1
            }
        };
        (
            range(0, lo[0], hi[0], self.nx),
            range(1, lo[1], hi[1], self.ny),
        )
    }

    /// The highest point seen over the rectangle `lo`..`hi` (x, y), with the centre of its cell;
    /// None where nothing was seen.
    pub fn highest_in(&self, lo: [f64; 2], hi: [f64; 2]) -> Option<Point3<f64>> {
        let r = self.spec.resolution;
        self.cells_in(lo, hi)
            .map(|(i, j)| (i, j, self.top[j * self.nx + i]))
            .filter(|(_, _, t)| t.is_finite())
            .max_by(|a, b| a.2.total_cmp(&b.2))
            .map(|(i, j, t)| {
                Point3::new(
                    self.spec.min[0] + (i as f64 + 0.5) * r,
                    self.spec.min[1] + (j as f64 + 0.5) * r,
                    f64::from(t),
                )
            })
    }

    /// The occupied cells that overlap the rectangle `lo`..`hi`: each cell's lower and upper
    /// corner (x, y) and its top.
    pub fn columns_in(
        &self,
        lo: [f64; 2],
        hi: [f64; 2],
    ) -> impl Iterator<Item = ([f64; 2], [f64; 2], f64)> + '_ {
        let r = self.spec.resolution;
        self.cells_in(lo, hi).filter_map(move |(i, j)| {
            let t = self.top[j * self.nx + i];
            let x = self.spec.min[0] + i as f64 * r;
            let y = self.spec.min[1] + j as f64 * r;
            t.is_finite()
                .then_some(([x, y], [x + r, y + r], f64::from(t)))
        })
    }

    /// The columns over the rectangle `lo`..`hi` whose top is above `z`: the ones of
    /// [`columns_in`](Self::columns_in) that reach that high, found without visiting the tiles
    /// that stay below it.
    pub fn columns_above(
        &self,
        lo: [f64; 2],
        hi: [f64; 2],
        z: f64,
    ) -> impl Iterator<Item = ([f64; 2], [f64; 2], f64)> + '_ {
        let r = self.spec.resolution;
        let (xs, ys) = self.ranges(lo, hi);
        let tiles_x = self.nx.div_ceil(TILE);
        let (tx, ty) = (
            xs.start / TILE..xs.end.div_ceil(TILE),
            ys.start / TILE..ys.end.div_ceil(TILE),
        );
        let above = move |t: f32| f64::from(t) > z;
        ty.flat_map(move |tj| tx.clone().map(move |ti| (ti, tj)))
            .filter(move |&(ti, tj)| above(self.tile_top[tj * tiles_x + ti]))
            .flat_map(move |(ti, tj)| {
                let cx = (ti * TILE).max(xs.start)..((ti + 1) * TILE).min(xs.end);
                let cy = (tj * TILE).max(ys.start)..((tj + 1) * TILE).min(ys.end);
                cy.flat_map(move |j| cx.clone().map(move |i| (i, j)))
            })
            .filter_map(move |(i, j)| {
                let t = self.top[j * self.nx + i];
                let x = self.spec.min[0] + i as f64 * r;
                let y = self.spec.min[1] + j as f64 * r;
                above(t).then_some(([x, y], [x + r, y + r], f64::from(t)))
            })
    }

    /// How many cells hold a point.
    pub fn occupied(&self) -> usize {
        self.top.iter().filter(|t| t.is_finite()).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    fn spec() -> GridSpec {
        GridSpec {
            min: [0.0, -0.5],
            max: [1.0, 0.5],
            resolution: 0.01,
        }
    }

    #[test]
    fn a_box_raises_the_cells_it_covers_and_no_others() {
        let mut m = HeightMap::new(spec()).unwrap();
        assert_eq!(m.highest_in([0.0, -0.5], [1.0, 0.5]), None);
        m.add_box([0.405, 0.105], [0.445, 0.145], 0.2);
        assert_eq!(m.occupied(), 25);
        let top = m.highest_in([0.3, 0.0], [0.5, 0.2]).unwrap();
        assert!(
            (top.z - 0.2).abs() < 1e-6 && (0.40..0.45).contains(&top.x),
            "{top}"
        );
        assert_eq!(m.highest_in([0.46, 0.0], [0.6, 0.2]), None);
        // a rectangle wholly outside the grid sees nothing; one that is not finite too
        assert_eq!(m.highest_in([2.0, 2.0], [3.0, 3.0]), None);
        assert_eq!(m.highest_in([f64::NAN, 0.0], [1.0, 0.2]), None);
    }

    #[test]
    fn columns_above_a_height_are_the_columns_that_reach_it() {
        let mut m = HeightMap::new(spec()).unwrap();
        // boxes of many heights, some across tile borders, some at the grid's edges
        let mut seed = 7u64;
        let mut next = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..40 {
            let (x, y) = (next() * 1.1 - 0.05, next() * 1.1 - 0.55);
            let (w, d) = (next() * 0.12, next() * 0.12);
            m.add_box([x, y], [x + w, y + d], next() * 0.3);
        }
        for _ in 0..500 {
            let (x, y, r) = (next() * 1.2 - 0.1, next() * 1.2 - 0.6, next() * 0.2);
            let z = next() * 0.35 - 0.02;
            let (lo, hi) = ([x - r, y - r], [x + r, y + r]);
            let want: Vec<_> = m.columns_in(lo, hi).filter(|c| c.2 > z).collect();
            let mut got: Vec<_> = m.columns_above(lo, hi, z).collect();
            let key = |c: &([f64; 2], [f64; 2], f64)| (c.0[1], c.0[0]);
            got.sort_by(|a, b| key(a).partial_cmp(&key(b)).unwrap());
            assert_eq!(got, want, "rectangle {lo:?}..{hi:?}, z {z}");
        }
        assert_eq!(m.columns_above([0.0, -0.5], [1.0, 0.5], 0.31).count(), 0);
    }

    #[test]
    fn bad_grids_are_refused() {
        for (min, max, r) in [
            ([0.0, 0.0], [1.0, 1.0], 0.0),
            ([0.0, 0.0], [1.0, 1.0], f64::NAN),
            ([1.0, 0.0], [0.0, 1.0], 0.01),
            ([0.0, 0.0], [f64::INFINITY, 1.0], 0.01),
            ([0.0, 0.0], [100.0, 100.0], 0.001),
        ] {
            let s = GridSpec {
                min,
                max,
                resolution: r,
            };
            assert!(
                matches!(HeightMap::new(s), Err(HeightMapError::BadGrid { .. })),
                "{s:?}"
            );
        }
    }

    #[test]
    fn a_camera_looking_down_sees_a_block_and_not_the_table_or_what_is_left_out() {
        // 1 m above the table at (0.5, 0), looking straight down: optical z = -base z
        let cam = PinholeCamera {
            width: 64,
            height: 48,
            fx: 60.0,
            fy: 60.0,
            cx: 32.0,
            cy: 24.0,
        };
        let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let camera_in_base = Isometry3::from_parts(Translation3::new(0.5, 0.0, 1.0), down);
        // the table at 1 m, a 10 cm block under the central 8 x 8 pixels
        let mut depth = vec![1.0f32; 64 * 48];
        for v in 20..28 {
            for u in 28..36 {
                depth[v * 64 + u] = 0.9;
            }
        }
        depth[0] = f32::NAN;
        depth[1] = 0.0;
        let points = depth_points(&depth, &cam, &camera_in_base, 1, 0.01).unwrap();
        // the table (at 0 m) is below the floor; NaN and 0 are no readings
        assert_eq!(points.len(), 64);
        let map = HeightMap::from_points(spec(), &points).unwrap();
        let top = map.highest_in([0.0, -0.5], [1.0, 0.5]).unwrap();
        assert!((top.z - 0.1).abs() < 1e-5, "{top}");
        assert!((top.x - 0.5).abs() < 0.07 && top.y.abs() < 0.07, "{top}");
        // each of the 8 x 8 pixels is 1.5 cm wide at 0.9 m: a cell each
        assert_eq!(map.occupied(), 64);
        let none = HeightMap::from_points(spec(), points.iter().filter(|p| p.z < 0.05)).unwrap();
        assert_eq!(none.occupied(), 0);
        // every other pixel each way
        assert_eq!(
            depth_points(&depth, &cam, &camera_in_base, 2, 0.01)
                .unwrap()
                .len(),
            16
        );
        assert_eq!(
            depth_points(&depth[1..], &cam, &camera_in_base, 1, 0.01),
            Err(HeightMapError::DepthSize {
                got: 64 * 48 - 1,
                width: 64,
                height: 48
            })
        );
    }
}
