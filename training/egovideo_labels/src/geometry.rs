//! Boxes, binary masks and the point rules of the pipeline, in plain Rust (no OpenCV): box IoU,
//! sampling points in a mask, the farthest point, the mask point nearest another mask, a mask's
//! principal axis.

/// A box in pixel coordinates of a frame, `x0 <= x1`, `y0 <= y1` (right and bottom exclusive).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BoxPx {
    pub x0: f32,
    pub y0: f32,
    pub x1: f32,
    pub y1: f32,
}

/// A point in pixel coordinates (x right, y down).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Pt {
    pub x: f32,
    pub y: f32,
}

impl Pt {
    pub fn new(x: f32, y: f32) -> Self {
        Self { x, y }
    }
    pub fn dist2(&self, o: &Pt) -> f32 {
        (self.x - o.x).powi(2) + (self.y - o.y).powi(2)
    }
}

impl BoxPx {
    pub fn new(x0: f32, y0: f32, x1: f32, y1: f32) -> Self {
        Self {
            x0: x0.min(x1),
            y0: y0.min(y1),
            x1: x0.max(x1),
            y1: y0.max(y1),
        }
    }
    pub fn width(&self) -> f32 {
        self.x1 - self.x0
    }
    pub fn height(&self) -> f32 {
        self.y1 - self.y0
    }
    pub fn area(&self) -> f32 {
        self.width().max(0.0) * self.height().max(0.0)
    }
    pub fn centre(&self) -> Pt {
        Pt::new((self.x0 + self.x1) / 2.0, (self.y0 + self.y1) / 2.0)
    }
    pub fn contains(&self, p: &Pt) -> bool {
        p.x >= self.x0 && p.x < self.x1 && p.y >= self.y0 && p.y < self.y1
    }
    pub fn intersection(&self, o: &BoxPx) -> Option<BoxPx> {
        let b = BoxPx {
            x0: self.x0.max(o.x0),
            y0: self.y0.max(o.y0),
            x1: self.x1.min(o.x1),
            y1: self.y1.min(o.y1),
        };
        (b.x1 > b.x0 && b.y1 > b.y0).then_some(b)
    }
    pub fn iou(&self, o: &BoxPx) -> f32 {
        let inter = self.intersection(o).map(|b| b.area()).unwrap_or(0.0);
        let union = self.area() + o.area() - inter;
        if union <= 0.0 {
            0.0
        } else {
            inter / union
        }
    }
    /// Grown by `frac` of its size on every side.
    pub fn expand(&self, frac: f32) -> BoxPx {
        let (dx, dy) = (self.width() * frac, self.height() * frac);
        BoxPx::new(self.x0 - dx, self.y0 - dy, self.x1 + dx, self.y1 + dy)
    }
    pub fn clip(&self, w: usize, h: usize) -> BoxPx {
        let (w, h) = (w as f32, h as f32);
        BoxPx::new(
            self.x0.clamp(0.0, w),
            self.y0.clamp(0.0, h),
            self.x1.clamp(0.0, w),
            self.y1.clamp(0.0, h),
        )
    }
    /// Integer pixel range `[x0, x1) x [y0, y1)` inside a `w x h` image.
    pub fn pixel_range(&self, w: usize, h: usize) -> (usize, usize, usize, usize) {
        let c = self.clip(w, h);
        (
            c.x0.floor() as usize,
            c.y0.floor() as usize,
            (c.x1.ceil() as usize).min(w),
            (c.y1.ceil() as usize).min(h),
        )
    }
    /// A square box around this one, `margin` of its larger side added on every side.
    pub fn square(&self, margin: f32) -> BoxPx {
        let c = self.centre();
        let half = self.width().max(self.height()) * (0.5 + margin);
        BoxPx::new(c.x - half, c.y - half, c.x + half, c.y + half)
    }
}

/// A binary mask, row-major, one byte per pixel (0 or 1).
#[derive(Debug, Clone, PartialEq)]
pub struct Mask {
    pub width: usize,
    pub height: usize,
    pub data: Vec<u8>,
}

impl Mask {
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            data: vec![0; width * height],
        }
    }
    pub fn get(&self, x: usize, y: usize) -> bool {
        self.data[y * self.width + x] != 0
    }
    pub fn set(&mut self, x: usize, y: usize, v: bool) {
        self.data[y * self.width + x] = v as u8;
    }
    pub fn at(&self, p: &Pt) -> bool {
        let (x, y) = (p.x.floor(), p.y.floor());
        x >= 0.0
            && y >= 0.0
            && (x as usize) < self.width
            && (y as usize) < self.height
            && self.get(x as usize, y as usize)
    }
    pub fn area(&self) -> usize {
        self.data.iter().filter(|&&v| v != 0).count()
    }
    pub fn is_empty(&self) -> bool {
        self.area() == 0
    }
    pub fn and(&self, o: &Mask) -> Mask {
        let data = self
            .data
            .iter()
            .zip(&o.data)
            .map(|(a, b)| (*a != 0 && *b != 0) as u8)
            .collect();
        Mask {
            width: self.width,
            height: self.height,
            data,
        }
    }
    /// The mask restricted to a box.
    pub fn and_box(&self, b: &BoxPx) -> Mask {
        let mut out = Mask::new(self.width, self.height);
        let (x0, y0, x1, y1) = b.pixel_range(self.width, self.height);
        for y in y0..y1 {
            for x in x0..x1 {
                out.data[y * self.width + x] = self.data[y * self.width + x];
            }
        }
        out
    }
    /// Pixel centres of the set pixels.
    pub fn points(&self) -> Vec<Pt> {
        let mut v = Vec::new();
        for y in 0..self.height {
            for x in 0..self.width {
                if self.get(x, y) {
                    v.push(Pt::new(x as f32 + 0.5, y as f32 + 0.5));
                }
            }
        }
        v
    }
    pub fn bbox(&self) -> Option<BoxPx> {
        let pts = self.points();
        if pts.is_empty() {
            return None;
        }
        let (mut x0, mut y0, mut x1, mut y1) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
        for p in &pts {
            x0 = x0.min(p.x - 0.5);
            y0 = y0.min(p.y - 0.5);
            x1 = x1.max(p.x + 0.5);
            y1 = y1.max(p.y + 0.5);
        }
        Some(BoxPx::new(x0, y0, x1, y1))
    }
}

/// `n` points spread over the mask's pixels (every k-th pixel in raster order, k chosen so `n` come
/// out): deterministic, and covering the whole region as random sampling would on average.
pub fn sample_points(mask: &Mask, n: usize) -> Vec<Pt> {
    let pts = mask.points();
    if pts.len() <= n || n == 0 {
        return pts;
    }
    let step = pts.len() as f64 / n as f64;
    (0..n)
        .map(|i| pts[((i as f64 + 0.5) * step) as usize])
        .collect()
}

pub fn mean_point(pts: &[Pt]) -> Option<Pt> {
    if pts.is_empty() {
        return None;
    }
    let n = pts.len() as f32;
    Some(Pt::new(
        pts.iter().map(|p| p.x).sum::<f32>() / n,
        pts.iter().map(|p| p.y).sum::<f32>() / n,
    ))
}

/// The mask pixel farthest from all the given points (the largest distance to the nearest of them):
/// the paper's fallback for the functional point when no tool-use clip exists.
pub fn farthest_point(mask: &Mask, from: &[Pt]) -> Option<Pt> {
    if from.is_empty() {
        return None;
    }
    mask.points()
        .into_iter()
        .map(|p| {
            let d = from.iter().map(|q| p.dist2(q)).fold(f32::MAX, f32::min);
            (p, d)
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(p, _)| p)
}

/// The pixel of `mask` nearest to any pixel of `other` (brute force over the two point sets'
/// boundaries is enough at crop sizes); `None` when either is empty.
pub fn nearest_point_to(mask: &Mask, other: &Mask) -> Option<Pt> {
    let a = boundary(mask).points();
    let b = boundary(other).points();
    if a.is_empty() || b.is_empty() {
        return None;
    }
    let mut best = (f32::MAX, a[0]);
    for p in &a {
        for q in &b {
            let d = p.dist2(q);
            if d < best.0 {
                best = (d, *p);
            }
        }
    }
    Some(best.1)
}

/// Set pixels with at least one unset 4-neighbour (or on the image border).
pub fn boundary(mask: &Mask) -> Mask {
    let mut out = Mask::new(mask.width, mask.height);
    for y in 0..mask.height {
        for x in 0..mask.width {
            if !mask.get(x, y) {
                continue;
            }
            let edge = x == 0
                || y == 0
                || x + 1 == mask.width
                || y + 1 == mask.height
                || !mask.get(x - 1, y)
                || !mask.get(x + 1, y)
                || !mask.get(x, y - 1)
                || !mask.get(x, y + 1);
            out.set(x, y, edge);
        }
    }
    out
}

/// The set pixel nearest to `p` (itself when it is set).
pub fn snap_to_mask(mask: &Mask, p: &Pt) -> Option<Pt> {
    if mask.at(p) {
        return Some(*p);
    }
    mask.points()
        .into_iter()
        .min_by(|a, b| a.dist2(p).total_cmp(&b.dist2(p)))
}

/// The principal axis of a mask: its centroid, unit direction and the extent of the pixels
/// along it (min and max of the projection).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axis {
    pub centre: Pt,
    pub dir: Pt,
    pub lo: f32,
    pub hi: f32,
}

impl Axis {
    pub fn point_at(&self, s: f32) -> Pt {
        Pt::new(
            self.centre.x + s * self.dir.x,
            self.centre.y + s * self.dir.y,
        )
    }
    pub fn project(&self, p: &Pt) -> f32 {
        (p.x - self.centre.x) * self.dir.x + (p.y - self.centre.y) * self.dir.y
    }
}

pub fn principal_axis(mask: &Mask) -> Option<Axis> {
    let pts = mask.points();
    if pts.len() < 3 {
        return None;
    }
    let c = mean_point(&pts)?;
    let (mut sxx, mut sxy, mut syy) = (0.0f64, 0.0f64, 0.0f64);
    for p in &pts {
        let (dx, dy) = ((p.x - c.x) as f64, (p.y - c.y) as f64);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let dir = Pt::new(theta.cos() as f32, theta.sin() as f32);
    let mut axis = Axis {
        centre: c,
        dir,
        lo: f32::MAX,
        hi: f32::MIN,
    };
    for p in &pts {
        let s = axis.project(p);
        axis.lo = axis.lo.min(s);
        axis.hi = axis.hi.max(s);
    }
    Some(axis)
}

/// Maps a point from one view of an elongated object to another by its position along the
/// principal axes, each measured from the end nearest that view's grasp reference (hand or
/// grasp point): the stand-in for the paper's foundation-feature correspondence when feature
/// matching finds too little.
pub fn map_along_axis(
    p: &Pt,
    from: &Axis,
    from_grasp: &Pt,
    to: &Axis,
    to_grasp: &Pt,
) -> Option<Pt> {
    let span_from = from.hi - from.lo;
    let span_to = to.hi - to.lo;
    if span_from <= 1.0 || span_to <= 1.0 {
        return None;
    }
    // t in [0, 1], 0 at the grasp end
    let grasp_at_lo = (from.project(from_grasp) - from.lo) < (from.hi - from.project(from_grasp));
    let s = from.project(p);
    let t = if grasp_at_lo {
        (s - from.lo) / span_from
    } else {
        (from.hi - s) / span_from
    };
    let t = t.clamp(0.0, 1.0);
    let to_grasp_at_lo = (to.project(to_grasp) - to.lo) < (to.hi - to.project(to_grasp));
    let s2 = if to_grasp_at_lo {
        to.lo + t * span_to
    } else {
        to.hi - t * span_to
    };
    Some(to.point_at(s2))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect_mask(w: usize, h: usize, x0: usize, y0: usize, x1: usize, y1: usize) -> Mask {
        let mut m = Mask::new(w, h);
        for y in y0..y1 {
            for x in x0..x1 {
                m.set(x, y, true);
            }
        }
        m
    }

    #[test]
    fn iou_of_boxes() {
        let a = BoxPx::new(0.0, 0.0, 10.0, 10.0);
        let b = BoxPx::new(5.0, 0.0, 15.0, 10.0);
        assert!((a.iou(&b) - 50.0 / 150.0).abs() < 1e-6);
        assert_eq!(a.iou(&BoxPx::new(20.0, 20.0, 30.0, 30.0)), 0.0);
        assert!((a.iou(&a) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn samples_cover_the_mask_and_stay_inside() {
        let m = rect_mask(50, 50, 10, 20, 30, 40);
        let pts = sample_points(&m, 20);
        assert_eq!(pts.len(), 20);
        assert!(pts.iter().all(|p| m.at(p)));
        let ys: Vec<f32> = pts.iter().map(|p| p.y).collect();
        assert!(ys.iter().cloned().fold(f32::MAX, f32::min) < 22.0);
        assert!(ys.iter().cloned().fold(f32::MIN, f32::max) > 37.0);
    }

    #[test]
    fn farthest_point_is_the_other_end() {
        // a horizontal bar; grasp points at the left end: the farthest point is at the right end
        let m = rect_mask(100, 20, 10, 5, 90, 15);
        let p = farthest_point(&m, &[Pt::new(12.0, 10.0)]).unwrap();
        assert!(p.x > 88.0, "{p:?}");
    }

    #[test]
    fn nearest_point_faces_the_other_mask() {
        let tool = rect_mask(100, 40, 5, 15, 50, 25);
        let target = rect_mask(100, 40, 70, 0, 95, 40);
        let p = nearest_point_to(&tool, &target).unwrap();
        assert!(p.x > 48.0 && tool.at(&p), "{p:?}");
    }

    #[test]
    fn axis_of_a_diagonal_bar_and_mapping_between_views() {
        let mut a = Mask::new(100, 100);
        for i in 10..90 {
            for d in 0..3 {
                a.set(i, (i + d).min(99), true);
            }
        }
        let ax = principal_axis(&a).unwrap();
        assert!((ax.dir.x.abs() - ax.dir.y.abs()).abs() < 0.05, "{ax:?}");
        // the other view: a horizontal bar, grasp end on the right
        let b = rect_mask(100, 100, 20, 40, 80, 44);
        let bx = principal_axis(&b).unwrap();
        // a point 3/4 of the way from the grasp end (10,10) in view a
        let p = Pt::new(70.0, 71.0);
        let q = map_along_axis(&p, &ax, &Pt::new(11.0, 11.0), &bx, &Pt::new(78.0, 42.0)).unwrap();
        assert!(
            (q.x - 35.0).abs() < 3.0 && (q.y - 42.0).abs() < 2.0,
            "{q:?}"
        );
    }

    #[test]
    fn square_crop_box_keeps_the_centre() {
        let b = BoxPx::new(10.0, 20.0, 50.0, 30.0).square(0.1);
        assert!((b.width() - 48.0).abs() < 1e-4 && (b.height() - 48.0).abs() < 1e-4);
        assert_eq!(b.centre(), Pt::new(30.0, 25.0));
    }
}
