//! Property tests (proptest) on the detector's request handlers with a real sim frame
//! (tests/data/frames/knife_cake) and the shipped target classifier (int8, as the node runs it):
//!
//! - `detect` (what the node runs for every DetectObjects request) with colour and depth images
//!   of the wrong size, step, encoding, byte order or length (0x0 and u32::MAX included), camera
//!   info with NaN, infinite, zero or negative intrinsics, distortion or a size that is not the
//!   image's, depth patches of NaN, inf, 0, negative or far readings, and odd target words;
//! - `find_target` of both target detectors (the crop classifier and the open-vocabulary toy
//!   model of tests/data/open_vocab_tiny) with the frame's proposals damaged: boxes with any u32
//!   coordinates (past the image, overflowing `x + w`), zero-size boxes, extra boxes, and colour
//!   buffers that do not match their size.
//!
//! Every request gets a well-formed answer or an error with a message; none panics (cases per
//! target: `affgrasp_fuzz`). Most damage is refused before the classifier runs, so that a case
//! costs milliseconds; the cases that pass validation run the whole pipeline.
//!
//! ONNX Runtime comes from `$AFFGRASP_VENV` (scripts/setup.sh) or `$ORT_DYLIB_PATH`.

use std::path::{Path, PathBuf};

use affgrasp_core::rgbd_crop::PixelBox;
use affgrasp_fixtures::frame_damage::{any_u32, damage_frame, frame_damage, FrameDamage};
use affgrasp_fixtures::Fixture;
use affgrasp_fuzz::fuzz;
use affgrasp_fuzz::proptest::prelude::*;
use affgrasp_wire::affgrasp::ObjectDetectionArray;
use affgrasp_wire::standard::{CameraInfo, Header, Image};
use detector::detect::detect;
use detector::proposals::{propose, Aabb, ProposalParams};
use detector::recognition::{
    box_iou, onnx_runtime_library, OpenVocabDetector, Precision, RecognitionError, RgbImage,
    TargetDetector, TargetMatch, TargetRecognizer,
};
use detector::recognizer::Recognizer;
use nalgebra::Point3;

fn classifier() -> TargetRecognizer {
    if let Err(e) = onnx_runtime_library() {
        panic!("{e} (run the tests through scripts/test.sh, which sets AFFGRASP_VENV)");
    }
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/target_classifier");
    TargetRecognizer::load_with(dir, 1, Precision::Int8).unwrap()
}

fn open_vocab_dir() -> PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/open_vocab_tiny")
}

/// The node's proposal parameters with its default configuration (config.rs).
fn node_params() -> ProposalParams {
    ProposalParams {
        max_height: 0.25,
        workspace: Some(Aabb {
            min: Point3::new(0.15, -0.60, -0.05),
            max: Point3::new(0.90, 0.60, 0.40),
        }),
        ..ProposalParams::default()
    }
}

/// One frame as the node receives it.
#[derive(Clone)]
struct Frame {
    color: Image,
    depth: Image,
    info: CameraInfo,
}

fn frame(fx: &Fixture) -> Frame {
    let header = Header::default();
    Frame {
        color: fx.color_image(&header),
        depth: fx.depth_image(&header),
        info: fx.camera_info(&header),
    }
}

const TARGETS: [&str; 10] = [
    "",
    "cake",
    "the cake",
    "knife",
    "hand me the knife",
    "unicorn",
    "red",
    "green",
    "  ",
    "kn\u{0}ife \u{1F52A}",
];

// ------------------------------------------------------------------------------------------------
// detect: damaged frames

/// Frame damage, or another target.
#[derive(Debug, Clone)]
enum Damage {
    Frame(FrameDamage),
    Target(&'static str),
}

fn damage() -> impl Strategy<Value = Damage> {
    prop_oneof![
        15 => frame_damage(1).prop_map(Damage::Frame),
        1 => prop::sample::select(TARGETS.to_vec()).prop_map(Damage::Target),
    ]
}

fn apply_frame(base: &Frame, damages: &[Damage]) -> (Frame, &'static str) {
    let mut f = base.clone();
    let mut target = "cake";
    for d in damages {
        match d {
            Damage::Frame(d) => damage_frame(
                d,
                Some(&mut f.color),
                &mut f.depth,
                &mut f.info,
                &base.depth,
            ),
            Damage::Target(t) => target = t,
        }
    }
    (f, target)
}

/// What an answer of `detect` promises: every detection's box is non-empty and inside the
/// colour image, its mask is a mono8 image of the box's size holding 0 or 255, its score is a
/// probability, its points and size are finite, ids are unique, and the target (when one was
/// asked for) is one of the detections.
fn check_detections(
    a: &ObjectDetectionArray,
    color: &Image,
    target: &str,
) -> Result<(), TestCaseError> {
    let (w, h) = (u64::from(color.width), u64::from(color.height));
    prop_assert!(!a.detections.is_empty());
    for d in &a.detections {
        let b = &d.r#box;
        prop_assert!(b.width > 0 && b.height > 0, "{b:?}");
        prop_assert!(
            u64::from(b.x_offset) + u64::from(b.width) <= w
                && u64::from(b.y_offset) + u64::from(b.height) <= h,
            "{b:?} is not inside the {w}x{h} image"
        );
        let m = &d.mask;
        prop_assert_eq!((m.width, m.height), (b.width, b.height));
        prop_assert_eq!(m.step, m.width);
        prop_assert_eq!(m.encoding.as_str(), "mono8");
        prop_assert_eq!(
            m.data.len() as u64,
            u64::from(m.width) * u64::from(m.height)
        );
        prop_assert!(m.data.iter().all(|v| *v == 0 || *v == 255));
        prop_assert!(m.data.contains(&255), "{}: an empty mask", d.id);
        prop_assert!((0.0..=1.0).contains(&d.score), "{}", d.score);
        prop_assert!(!d.label.is_empty());
        let (c, bc, s) = (&d.centroid, &d.base_centroid, &d.base_size);
        prop_assert!([c.x, c.y, c.z, bc.x, bc.y, bc.z, s.x, s.y, s.z]
            .iter()
            .all(|v| v.is_finite()));
        prop_assert!(s.x >= 0.0 && s.y >= 0.0 && s.z >= 0.0, "{s:?}");
    }
    let mut ids: Vec<&str> = a.detections.iter().map(|d| d.id.as_str()).collect();
    ids.sort_unstable();
    ids.dedup();
    prop_assert_eq!(ids.len(), a.detections.len());
    if target.is_empty() {
        prop_assert!(a.target_id.is_empty());
    } else {
        prop_assert!(ids.contains(&a.target_id.as_str()), "{}", a.target_id);
    }
    prop_assert_eq!(&a.header, &color.header);
    Ok(())
}

struct Detect {
    fx: Fixture,
    base: Frame,
    params: ProposalParams,
    recognizer: std::cell::RefCell<Recognizer>,
}

impl Detect {
    fn new() -> Detect {
        let fx = Fixture::load("knife_cake");
        let base = frame(&fx);
        Detect {
            fx,
            base,
            params: node_params(),
            recognizer: std::cell::RefCell::new(Recognizer::Classifier {
                model: classifier(),
                precision: Precision::Int8,
            }),
        }
    }

    fn run(&self, f: &Frame, target: &str) -> Result<ObjectDetectionArray, String> {
        detect(
            &f.color,
            &f.depth,
            &f.info,
            &self.fx.camera_in_base,
            &self.params,
            &mut self.recognizer.borrow_mut(),
            target,
        )
        .map_err(|e| e.to_string())
    }
}

#[test]
fn fuzz_detect_objects_requests_with_damaged_images_camera_info_and_depth() {
    let t = Detect::new();
    // the undamaged frame finds the cake: the damaged ones start from a working request
    let a = t.run(&t.base, "cake").unwrap();
    check_detections(&a, &t.base.color, "cake").unwrap();
    fuzz(
        "detector requests",
        prop::collection::vec(damage(), 1..4),
        |damages| {
            let (f, target) = apply_frame(&t.base, &damages);
            match t.run(&f, target) {
                Ok(a) => {
                    check_detections(&a, &f.color, target)?;
                    Ok(true)
                }
                Err(e) => {
                    prop_assert!(!e.is_empty());
                    Ok(false)
                }
            }
        },
    );
}

// ------------------------------------------------------------------------------------------------
// find_target: damaged boxes

#[derive(Debug, Clone)]
enum BoxDamage {
    /// Replace proposal `i % n`'s box.
    Box(usize, u32, u32, u32, u32),
    /// Move and resize proposal `i % n`'s box by a few pixels (saturating at 0 and u32::MAX).
    Shift(usize, i64, i64, i64, i64),
    Extra(u32, u32, u32, u32),
    Drop(usize),
    ImageSize(u32, u32),
    ImageTruncated(usize),
    /// A rectangle of the colour image (clipped to it) painted one colour.
    Paint(u32, u32, u32, u32, [u8; 3]),
}

fn box_damage() -> impl Strategy<Value = BoxDamage> {
    use BoxDamage as D;
    let shift = || -50i64..50;
    let colour = || prop::sample::select(vec![[230, 10, 10], [10, 230, 10], [10, 10, 230]]);
    // a whole quadrant (what the open-vocabulary toy model boxes) or any rectangle
    let quadrant = (0u32..2, 0u32..2).prop_map(|(qx, qy)| (qx * 320, qy * 240, 320, 240));
    let rect = (0u32..640, 0u32..480, 0u32..640, 0u32..480);
    prop_oneof![
        (any::<usize>(), any_u32(), any_u32(), any_u32(), any_u32())
            .prop_map(|(i, x, y, w, h)| D::Box(i, x, y, w, h)),
        (any::<usize>(), shift(), shift(), shift(), shift())
            .prop_map(|(i, x, y, w, h)| D::Shift(i, x, y, w, h)),
        (any_u32(), any_u32(), any_u32(), any_u32()).prop_map(|(x, y, w, h)| D::Extra(x, y, w, h)),
        any::<usize>().prop_map(D::Drop),
        (any_u32(), any_u32()).prop_map(|(w, h)| D::ImageSize(w, h)),
        any::<usize>().prop_map(D::ImageTruncated),
        (prop_oneof![quadrant, rect], colour())
            .prop_map(|((x, y, w, h), c)| D::Paint(x, y, w, h, c)),
    ]
}

/// The proposals and two colour buffers of one size: the real frame (for the classifier) and the
/// same frame with its top-right quadrant painted red (for the open-vocabulary toy model, which
/// only boxes coloured quadrants: it finds "red" and "cake" there and matches its box to the
/// proposals).
#[derive(Clone)]
struct Boxes {
    boxes: Vec<PixelBox>,
    rgb: [Vec<u8>; 2],
    width: u32,
    height: u32,
}

fn paint(rgb: &mut [u8], width: u32, height: u32, (x, y, w, h): (u32, u32, u32, u32), c: [u8; 3]) {
    let (x1, y1) = (
        (u64::from(x) + u64::from(w)).min(u64::from(width)),
        (u64::from(y) + u64::from(h)).min(u64::from(height)),
    );
    for v in u64::from(y)..y1 {
        for u in u64::from(x)..x1 {
            let o = (v * u64::from(width) + u) as usize * 3;
            if let Some(px) = rgb.get_mut(o..o + 3) {
                px.copy_from_slice(&c);
            }
        }
    }
}

fn apply_boxes(base: &Boxes, damages: &[BoxDamage]) -> Boxes {
    let mut b = base.clone();
    let shifted = |v: u32, by: i64| (i64::from(v) + by).clamp(0, i64::from(u32::MAX)) as u32;
    for d in damages {
        let n = b.boxes.len();
        match *d {
            BoxDamage::Box(i, x, y, w, h) if n > 0 => b.boxes[i % n] = PixelBox { x, y, w, h },
            BoxDamage::Shift(i, x, y, w, h) if n > 0 => {
                let p = &mut b.boxes[i % n];
                *p = PixelBox {
                    x: shifted(p.x, x),
                    y: shifted(p.y, y),
                    w: shifted(p.w, w),
                    h: shifted(p.h, h),
                };
            }
            BoxDamage::Drop(i) if n > 0 => {
                b.boxes.remove(i % n);
            }
            BoxDamage::Box(..) | BoxDamage::Shift(..) | BoxDamage::Drop(_) => {}
            BoxDamage::Extra(x, y, w, h) => b.boxes.push(PixelBox { x, y, w, h }),
            BoxDamage::ImageSize(w, h) => (b.width, b.height) = (w, h),
            BoxDamage::ImageTruncated(k) => {
                for rgb in &mut b.rgb {
                    let len = rgb.len();
                    rgb.truncate(k % (len + 1));
                }
            }
            BoxDamage::Paint(x, y, w, h, c) => {
                // in the undamaged layout
                for rgb in &mut b.rgb {
                    paint(rgb, base.width, base.height, (x, y, w, h), c);
                }
            }
        }
    }
    b
}

/// What a match promises: a score that is a probability, a label, and either the proposal it
/// names (an index into the boxes given, with that box) or, for the open-vocabulary detector
/// only, its own non-empty box inside the image.
fn check_match(m: &TargetMatch, b: &Boxes, own_box_allowed: bool) -> Result<(), TestCaseError> {
    prop_assert!((0.0..=1.0).contains(&m.score), "{}", m.score);
    prop_assert!(!m.label.is_empty());
    match m.proposal {
        Some(i) => {
            prop_assert!(i < b.boxes.len(), "proposal {i} of {}", b.boxes.len());
            prop_assert_eq!(m.bbox, b.boxes[i]);
        }
        None => {
            prop_assert!(own_box_allowed, "a match without a proposal");
            let bb = m.bbox;
            prop_assert!(bb.w > 0 && bb.h > 0);
            prop_assert!(
                u64::from(bb.x) + u64::from(bb.w) <= u64::from(b.width)
                    && u64::from(bb.y) + u64::from(bb.h) <= u64::from(b.height),
                "{bb:?}"
            );
        }
    }
    Ok(())
}

#[test]
fn fuzz_target_detectors_with_damaged_boxes() {
    let fx = Fixture::load("knife_cake");
    let (w, h) = (fx.camera.width, fx.camera.height);
    let props = propose(
        &fx.depth,
        &fx.camera,
        &fx.camera_in_base,
        None,
        &node_params(),
    )
    .unwrap();
    let mut marked = fx.rgb.clone();
    paint(&mut marked, w, h, (w / 2, 0, w / 2, h / 2), [230, 10, 10]);
    let base = Boxes {
        boxes: props.iter().map(|p| p.bbox).collect(),
        rgb: [fx.rgb.clone(), marked],
        width: w,
        height: h,
    };
    let classifier = std::cell::RefCell::new(classifier());
    let open_vocab = std::cell::RefCell::new(OpenVocabDetector::load(open_vocab_dir()).unwrap());
    // each detector with its own colour buffer
    let find = |b: &Boxes, which: usize, target: &str| {
        let image = RgbImage {
            rgb: &b.rgb[which],
            width: b.width,
            height: b.height,
        };
        if which == 0 {
            classifier
                .borrow_mut()
                .find_target(&image, &b.boxes, target)
        } else {
            open_vocab
                .borrow_mut()
                .find_target(&image, &b.boxes, target)
        }
    };
    // the undamaged proposals name the knife, and the toy model finds its red quadrant
    let m = find(&base, 0, "knife").unwrap().unwrap();
    check_match(&m, &base, false).unwrap();
    let m = find(&base, 1, "red").unwrap().unwrap();
    check_match(&m, &base, true).unwrap();
    fuzz(
        "detector target boxes",
        (
            prop::sample::select(TARGETS.to_vec()),
            prop::collection::vec(box_damage(), 1..4),
        ),
        |(target, damages)| {
            let b = apply_boxes(&base, &damages);
            let mut accepted = true;
            for (which, own_box_allowed) in [(0, false), (1, true)] {
                match find(&b, which, target) {
                    Ok(Some(m)) => check_match(&m, &b, own_box_allowed)?,
                    Ok(None) => {}
                    Err(e) => {
                        prop_assert!(!e.to_string().is_empty());
                        accepted = false;
                    }
                }
            }
            Ok(accepted)
        },
    );
}

// ------------------------------------------------------------------------------------------------
// Regressions: crashes the fuzz targets found, kept as plain tests

/// Boxes whose `x + w` or `y + h` pass u32::MAX, and boxes whose areas add up past u64::MAX:
/// the IoU is computed without overflowing (found by `fuzz_target_detectors_with_damaged_boxes`:
/// it panicked in `find_target` of the open-vocabulary detector).
#[test]
fn iou_of_boxes_reaching_past_u32_max_does_not_overflow() {
    let far = PixelBox {
        x: u32::MAX - 1,
        y: 0,
        w: u32::MAX,
        h: 10,
    };
    let near = PixelBox {
        x: 0,
        y: 0,
        w: 10,
        h: 10,
    };
    assert_eq!(box_iou(&far, &near), 0.0);
    let iou = box_iou(&far, &far);
    assert!((iou - 1.0).abs() < 1e-12, "{iou}");
    let huge = PixelBox {
        x: 0,
        y: 0,
        w: u32::MAX,
        h: u32::MAX,
    };
    assert!((box_iou(&huge, &huge) - 1.0).abs() < 1e-12);
    let iou = box_iou(&huge, &near);
    assert!(iou > 0.0 && iou < 1e-15, "{iou}");
}

/// The shrunk input of that crash: the toy model finds the red quadrant and matches its box
/// against a proposal with `x + w` past u32::MAX; the box overlaps nothing, so the model's own
/// box is the answer.
#[test]
fn open_vocab_target_with_a_proposal_past_u32_max_is_its_own_box() {
    let fx = Fixture::load("knife_cake");
    let (w, h) = (fx.camera.width, fx.camera.height);
    let mut rgb = fx.rgb.clone();
    paint(&mut rgb, w, h, (w / 2, 0, w / 2, h / 2), [230, 10, 10]);
    let image = RgbImage {
        rgb: &rgb,
        width: w,
        height: h,
    };
    let proposals = [PixelBox {
        x: 1,
        y: 0,
        w: u32::MAX,
        h: 0,
    }];
    let mut det = OpenVocabDetector::load(open_vocab_dir()).unwrap();
    let m = det.find_target(&image, &proposals, "red").unwrap().unwrap();
    assert_eq!(m.proposal, None);
    assert_eq!(
        (m.bbox.x, m.bbox.y, m.bbox.w, m.bbox.h),
        (w / 2, 0, w / 2, h / 2)
    );
}

/// A colour image whose width x height x 3 passes usize::MAX is refused as the wrong size
/// (found by `fuzz_target_detectors_with_damaged_boxes`: `RgbImage`'s size check overflowed).
#[test]
fn colour_image_of_a_size_past_usize_max_is_refused() {
    let rgb = vec![0u8; 64 * 48 * 3];
    let image = RgbImage {
        rgb: &rgb,
        width: u32::MAX,
        height: 1_431_655_766,
    };
    let boxes = [PixelBox {
        x: 10,
        y: 10,
        w: 20,
        h: 20,
    }];
    let e = classifier().crops(&image, &boxes).unwrap_err();
    assert!(matches!(e, RecognitionError::ImageSize { .. }), "{e}");
}

/// Colour, depth and camera info that agree on a u32::MAX x u32::MAX frame with u32::MAX steps
/// get an error, not a panic (found by
/// `fuzz_detect_objects_requests_with_damaged_images_camera_info_and_depth`: the decoders'
/// byte count overflowed; `affgrasp_core::image` now saturates it).
#[test]
fn frame_whose_layout_passes_usize_max_is_refused() {
    let t = Detect::new();
    let (f, target) = apply_frame(
        &t.base,
        &[Damage::Frame(FrameDamage::FrameLayout(
            u32::MAX,
            u32::MAX,
            u32::MAX,
        ))],
    );
    let e = t.run(&f, target).unwrap_err();
    assert!(
        e.contains("with step 4294967295 needs") && e.contains("bytes of data"),
        "{e}"
    );
}
