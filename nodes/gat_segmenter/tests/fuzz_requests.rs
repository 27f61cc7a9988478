//! Property tests (proptest) on the segmenter's request handler (`segment`, what the node runs
//! for every SegmentAffordances request) with a real sim frame (tests/data/frames/knife_cake),
//! the frame's objects as the detector reports them (a box and a mask local to it for each of the
//! knife, the cake, the block and the bottle) and the shipped model
//! (models/gat_mobilenetv2_sim_v5, with the depth feature injector, as the node runs it):
//!
//! - detections damaged: boxes with any u32 coordinates (past the image, overflowing `x + w`),
//!   zero-size boxes, boxes moved a few pixels off their masks, masks of the wrong size, step,
//!   encoding or length, extra, duplicate and dropped detections, empty and odd ids;
//! - the frame damaged: colour and depth images of the wrong size, step, encoding, byte order or
//!   length (0x0 and u32::MAX included), camera info with NaN, infinite, zero or negative
//!   intrinsics, distortion or a size that is not the image's, depth patches of NaN, inf, 0,
//!   negative or far readings (over any rectangle, or over the knife's handle or blade);
//! - the request: empty, unknown and odd affordance words, handover on and off.
//!
//! Every request gets a well-formed answer (the chosen object is one of the candidates with its
//! own box, its masks are mono8 images of the box's size holding 0 or 255, its scores are
//! probabilities, its graspable and functional points are finite means of pixels of its masks
//! that have a depth reading: never the origin of a part without depth) or an error with a
//! message; none panics (cases per target: `affgrasp_fuzz`). Most damage is refused before the
//! model runs, so that a case costs milliseconds; the cases that pass validation run the whole
//! pipeline (the count of those is printed beside the harness's line).
//!
//! ONNX Runtime comes from `$AFFGRASP_VENV` (scripts/setup.sh) or `$ORT_DYLIB_PATH`.

use std::cell::{Cell, RefCell};

use affgrasp_core::camera::PinholeCamera;
use affgrasp_core::image::depth_metres;
use affgrasp_core::task::Affordance;
use affgrasp_core::vocabulary::library_class;
use affgrasp_fixtures::frame_damage::{
    any_u32, bad_reading, damage_frame, frame_damage, set_depth, FrameDamage,
};
use affgrasp_fixtures::Fixture;
use affgrasp_fuzz::fuzz;
use affgrasp_fuzz::proptest::prelude::*;
use affgrasp_wire::affgrasp::{ObjectDetection, ObjectDetectionArray, SegmentAffordancesRequest};
use affgrasp_wire::standard::{CameraInfo, Header, Image, Point, RegionOfInterest, Time};
use gat_segmenter::model::GatModel;
use gat_segmenter::segment::{segment, SegmentParams, Segmented};
use nalgebra::{Isometry3, Point3};

mod common;
use common::{mono8, shipped_model, true_detection};

/// The node's defaults (config.rs).
const CROP_MARGIN: f64 = 0.15;
const MIN_AREA_PX: usize = 20;
const MIN_SCORE: f32 = 0.75;
const NON_TOOL_MIN_SCORE: f32 = 0.9;

// ------------------------------------------------------------------------------------------------
// The fixture: a sim render of the knife_cake scene (affgrasp_fixtures, tests/data/frames: 16-bit
// depth, RGB and instance/part label PNGs, and a JSON legend)

/// One request with the frame it is answered from, as the node holds them.
#[derive(Clone)]
struct Request {
    req: SegmentAffordancesRequest,
    color: Image,
    depth: Image,
    info: CameraInfo,
}

/// The frame and, as detections, every object of the legend with its box and its mask local to
/// the box (what the detector sends); the task is "cut".
fn request(fx: &Fixture) -> Request {
    let header = Header {
        stamp: Time {
            sec: 17,
            nanosec: 250_000_000,
        },
        frame_id: "camera_color_optical_frame".into(),
    };
    let detections = fx
        .instances()
        .iter()
        .map(|id| true_detection(fx, id, &header))
        .collect();
    let color = fx.color_image(&header);
    let depth = fx.depth_image(&header);
    let info = fx.camera_info(&header);
    Request {
        req: SegmentAffordancesRequest {
            detections: ObjectDetectionArray {
                header,
                target_id: "cake_1".into(),
                detections,
            },
            affordance: "cut".into(),
            handover: false,
        },
        color,
        depth,
        info,
    }
}

// ------------------------------------------------------------------------------------------------
// Damage

const AFFORDANCES: [&str; 10] = [
    "",
    "cut",
    "grasp",
    "pound",
    "Cut",
    "cut ",
    "cut cake",
    "unicorn",
    "c\u{0}ut",
    "\u{1F52A}",
];

const LABELS: [&str; 6] = ["knife", "cake", "bottle", "hand", "thing", ""];

const IDS: [&str; 4] = ["", "knife_1", " ", "\u{0}\u{1F52A}"];

/// Parts of the knife a depth patch can cover: its handle, its blade, all of it.
const PARTS: [&str; 3] = ["grasp", "cut", "knife"];

#[derive(Debug, Clone)]
enum Damage {
    /// Replace detection `i % n`'s box.
    Box(usize, u32, u32, u32, u32),
    /// Move and resize detection `i % n`'s box by a few pixels (saturating at 0 and u32::MAX).
    Shift(usize, i64, i64, i64, i64),
    /// Another detection with this box and a full mask (of the box's size when it is small).
    Extra(u32, u32, u32, u32),
    Duplicate(usize),
    Drop(usize),
    Id(usize, &'static str),
    /// The classifier's label and score of detection `i % n` (a non-tool named surely is not
    /// segmented; `NaN` and out-of-range scores are what a damaged message may hold).
    Label(usize, &'static str, f32),
    MaskSize(usize, u32, u32),
    MaskStep(usize, u32),
    MaskEncoding(usize, &'static str),
    MaskTruncated(usize, usize),
    Frame(FrameDamage),
    /// Depth readings of one part of the knife (`PARTS`) set to one value.
    PartDepth(&'static str, f32),
    Affordance(&'static str),
    Handover,
}

fn damage() -> impl Strategy<Value = Damage> {
    use Damage as D;
    let shift = || -50i64..50;
    // Damage that is mostly refused before the model runs (`R`) comes R times as often as damage
    // that mostly is not, so that most cases cost milliseconds and about 7 % run the model (the
    // test prints how many did; 2000 cases took 38 s on the project's 2-core machine).
    const R: u32 = 6;
    prop_oneof![
        // the detections
        R => (any::<usize>(), any_u32(), any_u32(), any_u32(), any_u32())
            .prop_map(|(i, x, y, w, h)| D::Box(i, x, y, w, h)),
        1 => (any::<usize>(), shift(), shift(), shift(), shift())
            .prop_map(|(i, x, y, w, h)| D::Shift(i, x, y, w, h)),
        R => (any_u32(), any_u32(), any_u32(), any_u32())
            .prop_map(|(x, y, w, h)| D::Extra(x, y, w, h)),
        1 => any::<usize>().prop_map(D::Duplicate),
        1 => any::<usize>().prop_map(D::Drop),
        1 => (any::<usize>(), prop::sample::select(IDS.to_vec())).prop_map(|(i, s)| D::Id(i, s)),
        1 => (
            any::<usize>(),
            prop::sample::select(LABELS.to_vec()),
            prop_oneof![0.0f32..=1.0, Just(f32::NAN), Just(-1.0f32), Just(7.0f32)]
        )
            .prop_map(|(i, l, s)| D::Label(i, l, s)),
        1 => (any::<usize>(), 0u32..300, 0u32..300).prop_map(|(i, w, h)| D::MaskSize(i, w, h)),
        1 => (any::<usize>(), any_u32()).prop_map(|(i, s)| D::MaskStep(i, s)),
        1 => (
            any::<usize>(),
            prop::sample::select(vec!["mono16", "rgb8", "", "32FC1", "8UC1"])
        )
            .prop_map(|(i, e)| D::MaskEncoding(i, e)),
        1 => (any::<usize>(), any::<usize>()).prop_map(|(i, n)| D::MaskTruncated(i, n)),
        // the frame: 14 kinds R times as likely as its depth patch
        14 * R + 1 => frame_damage(R).prop_map(D::Frame),
        1 => (prop::sample::select(PARTS.to_vec()), bad_reading())
            .prop_map(|(p, v)| D::PartDepth(p, v)),
        // the request
        R => prop::sample::select(AFFORDANCES.to_vec()).prop_map(D::Affordance),
        1 => Just(D::Handover),
    ]
}

struct Base {
    fx: Fixture,
    request: Request,
    /// Full-image masks of `PARTS`.
    parts: Vec<Vec<bool>>,
}

fn base() -> Base {
    let fx = Fixture::load("knife_cake");
    let request = request(&fx);
    let parts = PARTS
        .iter()
        .map(|p| match *p {
            "knife" => fx.mask(|l| l["instance"] == "knife_1"),
            part => fx.mask(|l| l["instance"] == "knife_1" && l["part"] == part),
        })
        .collect();
    Base { fx, request, parts }
}

/// Sets the depth readings of `pixel`s (in the undamaged layout: rows of `step` bytes, 4 bytes a
/// reading) to `value`, where the (damaged) buffer still has them.
fn apply(b: &Base, damages: &[Damage]) -> Request {
    let mut r = b.request.clone();
    let shifted = |v: u32, by: i64| (i64::from(v) + by).clamp(0, i64::from(u32::MAX)) as u32;
    let header = r.color.header.clone();
    for d in damages {
        let dets = &mut r.req.detections.detections;
        let n = dets.len();
        match *d {
            Damage::Box(i, x, y, w, h) if n > 0 => {
                dets[i % n].r#box = RegionOfInterest {
                    x_offset: x,
                    y_offset: y,
                    width: w,
                    height: h,
                    do_rectify: false,
                }
            }
            Damage::Shift(i, x, y, w, h) if n > 0 => {
                let bx = &mut dets[i % n].r#box;
                bx.x_offset = shifted(bx.x_offset, x);
                bx.y_offset = shifted(bx.y_offset, y);
                bx.width = shifted(bx.width, w);
                bx.height = shifted(bx.height, h);
            }
            Damage::Duplicate(i) if n > 0 => {
                let copy = dets[i % n].clone();
                dets.push(copy);
            }
            Damage::Drop(i) if n > 0 => {
                dets.remove(i % n);
            }
            Damage::Id(i, id) if n > 0 => dets[i % n].id = id.into(),
            Damage::Label(i, label, score) if n > 0 => {
                (dets[i % n].label, dets[i % n].score) = (label.into(), score)
            }
            Damage::MaskSize(i, w, h) if n > 0 => {
                (dets[i % n].mask.width, dets[i % n].mask.height) = (w, h)
            }
            Damage::MaskStep(i, s) if n > 0 => dets[i % n].mask.step = s,
            Damage::MaskEncoding(i, e) if n > 0 => dets[i % n].mask.encoding = e.into(),
            Damage::MaskTruncated(i, k) if n > 0 => {
                let m = &mut dets[i % n].mask.data;
                let len = m.len();
                m.truncate(k % (len + 1));
            }
            Damage::Box(..)
            | Damage::Shift(..)
            | Damage::Duplicate(_)
            | Damage::Drop(_)
            | Damage::Id(..)
            | Damage::Label(..)
            | Damage::MaskSize(..)
            | Damage::MaskStep(..)
            | Damage::MaskEncoding(..)
            | Damage::MaskTruncated(..) => {}
            Damage::Extra(x, y, w, h) => {
                let (mw, mh) = if u64::from(w) * u64::from(h) <= 640 * 480 {
                    (w, h)
                } else {
                    (1, 1)
                };
                dets.push(ObjectDetection {
                    id: format!("extra_{n}"),
                    label: "thing".into(),
                    score: 0.5,
                    r#box: RegionOfInterest {
                        x_offset: x,
                        y_offset: y,
                        width: w,
                        height: h,
                        do_rectify: false,
                    },
                    mask: mono8(&header, mw, mh, vec![255; (mw * mh) as usize]),
                    ..Default::default()
                });
            }
            Damage::Frame(ref d) => damage_frame(
                d,
                Some(&mut r.color),
                &mut r.depth,
                &mut r.info,
                &b.request.depth,
            ),
            Damage::PartDepth(part, value) => {
                let k = PARTS.iter().position(|p| *p == part).unwrap();
                let w = u64::from(b.fx.camera.width);
                let pixels = (b.parts[k].iter().enumerate())
                    .filter(|(_, m)| **m)
                    .map(|(i, _)| (i as u64 % w, i as u64 / w));
                set_depth(&mut r.depth, &b.request.depth, pixels, value);
            }
            Damage::Affordance(a) => r.req.affordance = a.into(),
            Damage::Handover => r.req.handover = !r.req.handover,
        }
    }
    r
}

// ------------------------------------------------------------------------------------------------
// The property

/// The mean in the base frame of the back-projected pixels of a mask local to `b` that have a
/// depth reading (finite and positive), or None when none has one.
fn part_mean(
    mask: &Image,
    b: &RegionOfInterest,
    depth: &[f32],
    camera: &PinholeCamera,
    camera_in_base: &Isometry3<f64>,
) -> Option<Point3<f64>> {
    let w = camera.width as usize;
    let (mut sum, mut n) = (nalgebra::Vector3::zeros(), 0usize);
    for (k, m) in mask.data.iter().enumerate() {
        let (c, r) = (k % b.width as usize, k / b.width as usize);
        let (u, v) = (b.x_offset as usize + c, b.y_offset as usize + r);
        let z = depth[v * w + u];
        if *m != 0 && z.is_finite() && z > 0.0 {
            let p = camera.deproject(u as f64, v as f64, f64::from(z));
            sum += (camera_in_base * p).coords;
            n += 1;
        }
    }
    (n > 0).then(|| Point3::from(sum / n as f64))
}

/// What an answer of `segment` promises.
fn check_answer(
    s: &Segmented,
    r: &Request,
    camera_in_base: &Isometry3<f64>,
) -> Result<(), TestCaseError> {
    let dets = &r.req.detections.detections;
    let used = if r.req.handover {
        &dets[..1]
    } else {
        &dets[..]
    };
    let a = &s.chosen;
    prop_assert_eq!(s.scores.len(), used.len());
    // NaN: not segmented, which only a candidate the classifier surely names as no tool may be
    for (d, v) in used.iter().zip(&s.scores) {
        let no_tool =
            library_class(&d.label).is_some_and(|class| Affordance::of_tool(class).is_none());
        if v.is_nan() {
            prop_assert!(
                !r.req.handover && no_tool && d.score >= NON_TOOL_MIN_SCORE,
                "{} ({} {}) not segmented",
                d.id,
                d.label,
                d.score
            );
        } else {
            prop_assert!((0.0..=1.0).contains(v), "{:?}", s.scores);
        }
    }
    prop_assert!(a.score >= MIN_SCORE && a.score <= 1.0, "{}", a.score);
    prop_assert!(
        s.scores.iter().all(|v| !(*v > a.score)),
        "{} of {:?}",
        a.score,
        s.scores
    );
    // the chosen object is a candidate with its own box, and scored what the answer says
    prop_assert!(
        used.iter()
            .zip(&s.scores)
            .any(|(d, v)| d.id == a.object_id && d.r#box == a.r#box && *v == a.score),
        "{} {:?} is not a candidate",
        a.object_id,
        a.r#box
    );
    prop_assert_eq!(&a.affordance, &r.req.affordance);
    prop_assert_eq!(&a.header, &r.color.header);
    let b = &a.r#box;
    prop_assert!(b.width > 0 && b.height > 0, "{b:?}");
    prop_assert!(
        u64::from(b.x_offset) + u64::from(b.width) <= u64::from(r.color.width)
            && u64::from(b.y_offset) + u64::from(b.height) <= u64::from(r.color.height),
        "{b:?} is not inside the {}x{} image",
        r.color.width,
        r.color.height
    );
    // the masks: mono8 of the box's size, 0 or 255, the functional part at least min_area_px
    for (what, m, least) in [
        ("graspable", &a.graspable_mask, 1),
        ("functional", &a.functional_mask, MIN_AREA_PX),
    ] {
        prop_assert_eq!((m.width, m.height), (b.width, b.height), "{}", what);
        prop_assert_eq!(m.step, m.width);
        prop_assert_eq!(m.encoding.as_str(), "mono8");
        prop_assert_eq!(&m.header, &r.color.header);
        prop_assert_eq!(
            m.data.len() as u64,
            u64::from(m.width) * u64::from(m.height)
        );
        prop_assert!(m.data.iter().all(|v| *v == 0 || *v == 255));
        let set = m.data.iter().filter(|v| **v == 255).count();
        prop_assert!(set >= least, "{what}: {set} pixels");
    }
    // the points: finite means of the masks' pixels with depth (the frame decoded as it was, since
    // the answer says it could be)
    let depth = depth_metres(&r.depth).map_err(|e| TestCaseError::fail(e.to_string()))?;
    let camera =
        PinholeCamera::from_camera_info(&r.info).map_err(|e| TestCaseError::fail(e.to_string()))?;
    for (what, m, p) in [
        ("graspable", &a.graspable_mask, &a.graspable_point),
        ("functional", &a.functional_mask, &a.functional_point),
    ] {
        let Point { x, y, z } = *p;
        prop_assert!([x, y, z].iter().all(|v| v.is_finite()), "{what}: {p:?}");
        let Some(want) = part_mean(m, b, &depth, &camera, camera_in_base) else {
            return Err(TestCaseError::fail(format!(
                "{what} point {p:?} of a part without depth"
            )));
        };
        let err = (Point3::new(x, y, z) - want).norm();
        prop_assert!(
            err <= 1e-9 * (1.0 + want.coords.norm()),
            "{what}: {p:?}, its mask's pixels with depth average {want:?}"
        );
    }
    Ok(())
}

struct Segmenter {
    base: Base,
    model: RefCell<GatModel>,
}

impl Segmenter {
    fn new() -> Segmenter {
        Segmenter {
            base: base(),
            model: RefCell::new(shipped_model()),
        }
    }

    /// `segment` with the node's defaults.
    fn run(&self, r: &Request) -> Result<Segmented, String> {
        self.run_with(r, Some(NON_TOOL_MIN_SCORE))
    }

    /// `segment` with the node's defaults but `skip_non_tools_above`.
    fn run_with(&self, r: &Request, skip: Option<f32>) -> Result<Segmented, String> {
        segment(
            &r.req,
            &r.color,
            &r.depth,
            &r.info,
            &self.base.fx.camera_in_base,
            &mut self.model.borrow_mut(),
            &SegmentParams {
                crop_margin: CROP_MARGIN,
                min_area_px: MIN_AREA_PX,
                min_score: MIN_SCORE,
                skip_non_tools_above: skip,
            },
        )
        .map_err(|e| e.to_string())
    }

    /// `run` on the request with `damages`, with the answer checked.
    fn check(&self, damages: &[Damage]) -> Result<Result<Segmented, String>, TestCaseError> {
        let r = apply(&self.base, damages);
        match self.run(&r) {
            Ok(s) => {
                check_answer(&s, &r, &self.base.fx.camera_in_base)?;
                Ok(Ok(s))
            }
            Err(e) => {
                prop_assert!(!e.is_empty());
                Ok(Err(e))
            }
        }
    }
}

/// Errors that come after the model ran (every other error refuses the request before it).
fn after_the_model(e: &str) -> bool {
    e.starts_with("no object affords")
        || e.contains("has no graspable part in view")
        || e.contains("has no valid depth")
}

#[test]
fn fuzz_segment_affordances_requests_with_damaged_detections_frames_and_words() {
    let t = Segmenter::new();
    // the undamaged request chooses the knife: the damaged ones start from a working request
    let s = t.check(&[]).unwrap().unwrap();
    assert_eq!(s.chosen.object_id, "knife_1");
    let ran = Cell::new(0usize);
    let c = fuzz(
        "gat_segmenter requests",
        prop::collection::vec(damage(), 1..4),
        |damages| match t.check(&damages)? {
            Ok(_) => {
                ran.set(ran.get() + 1);
                Ok(true)
            }
            Err(e) => {
                if after_the_model(&e) {
                    ran.set(ran.get() + 1);
                }
                Ok(false)
            }
        },
    );
    let cases = c.accepted + c.refused;
    println!(
        "fuzz gat_segmenter requests: {} of {cases} cases ran the model",
        ran.get()
    );
    // about 7 %: at least one in fifty (when there are enough cases to tell)
    if cases >= 100 {
        assert!(c.accepted > 0, "no damaged request was answered: {c:?}");
        assert!(
            ran.get() * 50 >= cases,
            "{} of {cases} ran the model",
            ran.get()
        );
    }
}

/// The fixture's candidates are named surely (0.9): the block, the bottle and the cake are no tools
/// and get no crop, the knife is segmented and chosen with the score it has when every crop runs;
/// named less surely, the block is segmented again.
#[test]
fn candidates_surely_named_as_no_tool_get_no_crop_and_the_choice_stays() {
    let t = Segmenter::new();
    let r = apply(&t.base, &[]);
    let labels: Vec<&str> = (r.req.detections.detections.iter())
        .map(|d| d.label.as_str())
        .collect();
    assert_eq!(labels, ["block", "bottle", "cake", "knife"]);
    let run = |r: &Request, skip: Option<f32>| t.run_with(r, skip).unwrap();
    let skipped = run(&r, Some(NON_TOOL_MIN_SCORE));
    let every = run(&r, None);
    assert_eq!(skipped.chosen.object_id, "knife_1");
    assert_eq!(every.chosen.object_id, "knife_1");
    assert!(
        skipped.scores[0].is_nan() && skipped.scores[2].is_nan(),
        "{:?}",
        skipped.scores
    );
    assert!(
        every.scores.iter().all(|s| s.is_finite()),
        "{:?}",
        every.scores
    );
    assert!(
        (skipped.scores[3] - every.scores[3]).abs() < 1e-3,
        "{:?} {:?}",
        skipped.scores,
        every.scores
    );
    let unsure = apply(&t.base, &[Damage::Label(0, "block", 0.6)]);
    let s = run(&unsure, Some(NON_TOOL_MIN_SCORE));
    assert!(
        s.scores[0].is_finite() && s.scores[2].is_nan(),
        "{:?}",
        s.scores
    );
}

// ------------------------------------------------------------------------------------------------
// Regressions: crashes the fuzz target found, kept as plain tests

/// A detection whose mask has a step so large that a byte offset (row x step + column) passes
/// u32::MAX is read without overflowing: the rows past the mask's data are not the object's
/// (found by the fuzz target: `full_mask` added up the offset in u32 and panicked; this is the
/// input it shrank to, the block's mask with row 39 starting 21 bytes short of u32::MAX). The
/// other objects are segmented as before: the knife is chosen.
#[test]
fn mask_with_a_step_past_u32_max_over_its_rows_is_read_without_overflow() {
    let t = Segmenter::new();
    let dets = &t.base.request.req.detections.detections;
    assert_eq!(dets[0].id, "block_1");
    let (w, h) = (dets[0].mask.width, dets[0].mask.height);
    assert!(u64::from(h - 1) * 110_127_366 + u64::from(w - 1) > u64::from(u32::MAX));
    let s = t
        .check(&[Damage::MaskStep(0, 110_127_366)])
        .unwrap()
        .unwrap();
    assert_eq!(s.chosen.object_id, "knife_1");
}

/// The same with the knife's own mask and a step of u32::MAX: only the first row of its mask is
/// read, which cannot afford cutting; the answer is an error (or another object), not a panic.
#[test]
fn chosen_objects_mask_with_a_step_of_u32_max_is_read_without_overflow() {
    let t = Segmenter::new();
    let dets = &t.base.request.req.detections.detections;
    let knife = dets.iter().position(|d| d.id == "knife_1").unwrap();
    assert!(dets[knife].mask.height > 2);
    match t.check(&[Damage::MaskStep(knife, u32::MAX)]).unwrap() {
        Ok(s) => assert_ne!(s.chosen.object_id, "knife_1"),
        Err(e) => assert!(e.starts_with("no object affords cut"), "{e}"),
    }
}

/// Colour, depth and camera info that agree on a u32::MAX x u32::MAX frame with u32::MAX steps
/// (the boxes inside it) get an error, not a panic (found by the fuzz target: the decoders' byte
/// count overflowed; `affgrasp_core::image` now saturates it).
#[test]
fn frame_whose_layout_passes_usize_max_is_refused() {
    let t = Segmenter::new();
    let e = t
        .check(&[Damage::Frame(FrameDamage::FrameLayout(
            u32::MAX,
            u32::MAX,
            u32::MAX,
        ))])
        .unwrap()
        .unwrap_err();
    assert!(
        e.contains("with step 4294967295 needs") && e.contains("bytes of data"),
        "{e}"
    );
}
