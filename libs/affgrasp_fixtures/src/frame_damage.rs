//! Damaged RGB-D frames for the camera nodes' fuzz tests: one vocabulary of what can be wrong with
//! a frame (sizes, steps, encodings, truncated data, byte order, camera intrinsics, depth
//! readings), its proptest strategy, and how each damage is applied to a colour image, a depth
//! image and their camera info.

use affgrasp_fuzz::proptest::prelude::*;
use affgrasp_wire::standard::{CameraInfo, Image};

/// One thing wrong with a frame.
#[derive(Debug, Clone)]
pub enum FrameDamage {
    ColorSize(u32, u32),
    DepthSize(u32, u32),
    /// Colour, depth and camera info all claim this size (they agree, the data does not).
    FrameSize(u32, u32),
    /// As `FrameSize`, with this step for both images.
    FrameLayout(u32, u32, u32),
    ColorStep(u32),
    DepthStep(u32),
    ColorEncoding(&'static str),
    DepthEncoding(&'static str),
    ColorTruncated(usize),
    DepthTruncated(usize),
    DepthBigEndian,
    Intrinsic(usize, f64),
    InfoSize(u32, u32),
    Distortion(f64),
    /// Depth readings in a rectangle (clipped to the image) set to one value.
    DepthPatch(u32, u32, u32, u32, f32),
}

/// Any u32, with the edges and in-image values more often than chance would give them.
pub fn any_u32() -> impl Strategy<Value = u32> + Clone {
    prop_oneof![
        any::<u32>(),
        Just(u32::MAX),
        Just(u32::MAX - 1),
        Just(0u32),
        0u32..700
    ]
}

/// Depth readings no camera should send, and some it may.
pub fn bad_reading() -> impl Strategy<Value = f32> + Clone {
    prop::sample::select(vec![
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        0.0,
        -0.5,
        1e9,
        f32::MIN_POSITIVE,
    ])
}

/// Frame damage; every kind `weight` times as likely as a depth patch (damage that is refused
/// before any pixel is read against damage that reaches the algorithm).
pub fn frame_damage(weight: u32) -> impl Strategy<Value = FrameDamage> {
    use FrameDamage as D;
    let number = prop::sample::select(vec![f64::NAN, f64::INFINITY, 0.0, -1.0, 1e12, 1e-12]);
    let w = weight;
    prop_oneof![
        w => (any_u32(), any_u32()).prop_map(|(w, h)| D::ColorSize(w, h)),
        w => (any_u32(), any_u32()).prop_map(|(w, h)| D::DepthSize(w, h)),
        w => (any_u32(), any_u32()).prop_map(|(w, h)| D::FrameSize(w, h)),
        w => (any_u32(), any_u32(), any_u32()).prop_map(|(w, h, s)| D::FrameLayout(w, h, s)),
        w => any_u32().prop_map(D::ColorStep),
        w => any_u32().prop_map(D::DepthStep),
        w => prop::sample::select(vec!["bgr8", "mono8", "rgba8", "", "32FC1", "RGB8"])
            .prop_map(D::ColorEncoding),
        w => prop::sample::select(vec!["16UC1", "mono16", "rgb8", "", "64FC1", "32fc1"])
            .prop_map(D::DepthEncoding),
        w => any::<usize>().prop_map(D::ColorTruncated),
        w => any::<usize>().prop_map(D::DepthTruncated),
        w => Just(D::DepthBigEndian),
        w => (0usize..9, number.clone()).prop_map(|(i, v)| D::Intrinsic(i, v)),
        w => (any_u32(), any_u32()).prop_map(|(w, h)| D::InfoSize(w, h)),
        w => number.prop_map(D::Distortion),
        1 => (0u32..700, 0u32..500, any_u32(), any_u32(), bad_reading())
            .prop_map(|(x, y, w, h, v)| D::DepthPatch(x, y, w, h, v)),
    ]
}

/// Sets the 32FC1 readings at `pixels` (u, v) to `value`, at their places in the undamaged
/// layout of `base` (4 bytes per reading, rows of `base.step` bytes); places past the data are
/// left out.
pub fn set_depth(
    depth: &mut Image,
    base: &Image,
    pixels: impl Iterator<Item = (u64, u64)>,
    value: f32,
) {
    let step = base.step as usize;
    for (u, v) in pixels {
        let o = v as usize * step + u as usize * 4;
        if let Some(px) = depth.data.get_mut(o..o + 4) {
            px.copy_from_slice(&value.to_le_bytes());
        }
    }
}

/// Applies `d` to a frame whose undamaged depth image is `base_depth`. A depth-only frame has no
/// `color`: colour damage then leaves it as it is.
pub fn damage_frame(
    d: &FrameDamage,
    color: Option<&mut Image>,
    depth: &mut Image,
    info: &mut CameraInfo,
    base_depth: &Image,
) {
    use FrameDamage as D;
    match *d {
        D::ColorSize(w, h) => {
            if let Some(c) = color {
                (c.width, c.height) = (w, h);
            }
        }
        D::DepthSize(w, h) => (depth.width, depth.height) = (w, h),
        D::FrameSize(w, h) => {
            if let Some(c) = color {
                (c.width, c.height) = (w, h);
            }
            (depth.width, depth.height) = (w, h);
            (info.width, info.height) = (w, h);
        }
        D::FrameLayout(w, h, step) => {
            if let Some(c) = color {
                (c.width, c.height, c.step) = (w, h, step);
            }
            (depth.width, depth.height, depth.step) = (w, h, step);
            (info.width, info.height) = (w, h);
        }
        D::ColorStep(s) => {
            if let Some(c) = color {
                c.step = s;
            }
        }
        D::DepthStep(s) => depth.step = s,
        D::ColorEncoding(e) => {
            if let Some(c) = color {
                c.encoding = e.into();
            }
        }
        D::DepthEncoding(e) => depth.encoding = e.into(),
        D::ColorTruncated(n) => {
            if let Some(c) = color {
                let len = c.data.len();
                c.data.truncate(n % (len + 1));
            }
        }
        D::DepthTruncated(n) => {
            let len = depth.data.len();
            depth.data.truncate(n % (len + 1));
        }
        D::DepthBigEndian => depth.is_bigendian = 1,
        D::Intrinsic(i, v) => info.k[i] = v,
        D::InfoSize(w, h) => (info.width, info.height) = (w, h),
        D::Distortion(v) => {
            if let Some(d0) = info.d.first_mut() {
                *d0 = v;
            }
        }
        D::DepthPatch(x, y, w, h, value) => {
            let (iw, ih) = (u64::from(base_depth.width), u64::from(base_depth.height));
            let (x1, y1) = (
                (u64::from(x) + u64::from(w)).min(iw),
                (u64::from(y) + u64::from(h)).min(ih),
            );
            let pixels = (u64::from(y)..y1).flat_map(|v| (u64::from(x)..x1).map(move |u| (u, v)));
            set_depth(depth, base_depth, pixels, value);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn depth_image(w: u32, h: u32) -> Image {
        Image {
            width: w,
            height: h,
            step: w * 4,
            encoding: "32FC1".into(),
            data: vec![0; (w * h * 4) as usize],
            ..Default::default()
        }
    }

    #[test]
    fn a_depth_patch_is_clipped_to_the_image_and_set_in_the_undamaged_layout() {
        let base = depth_image(4, 3);
        let mut depth = base.clone();
        let mut info = CameraInfo::default();
        let patch = FrameDamage::DepthPatch(2, 1, u32::MAX, u32::MAX, 7.0);
        damage_frame(&patch, None, &mut depth, &mut info, &base);
        let readings: Vec<f32> = (depth.data.chunks_exact(4))
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        let set: Vec<usize> = (0..readings.len())
            .filter(|i| readings[*i] == 7.0)
            .collect();
        // (2,1) (3,1) (2,2) (3,2) of a 4x3 image
        assert_eq!(set, [6, 7, 10, 11]);
    }

    #[test]
    fn colour_damage_leaves_a_depth_only_frame_alone_and_reaches_a_colour_one() {
        let base = depth_image(4, 3);
        let (mut depth, mut info) = (base.clone(), CameraInfo::default());
        let mut color = Image::default();
        let d = FrameDamage::FrameLayout(9, 8, 7);
        damage_frame(&d, None, &mut depth, &mut info, &base);
        assert_eq!(
            (depth.width, depth.height, depth.step, info.width),
            (9, 8, 7, 9)
        );
        damage_frame(&d, Some(&mut color), &mut depth, &mut info, &base);
        assert_eq!((color.width, color.height, color.step), (9, 8, 7));
        damage_frame(
            &FrameDamage::ColorTruncated(0),
            None,
            &mut depth,
            &mut info,
            &base,
        );
        assert_eq!(depth.data.len(), base.data.len());
    }
}
