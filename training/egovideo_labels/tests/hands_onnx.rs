//! The hand detector: the ONNX Runtime path on a tiny palm-shaped model this test writes by hand
//! (known anchor, box and keypoints; its score depends on the mean of the input tensor, so the
//! letterbox's black padding and the [0, 1] scaling are checked too); the pipeline filling hands into
//! a detections file that has only objects; and, when `scripts/hand_models.sh` has been run, the
//! real converted MediaPipe palm model.

use std::path::Path;

use egovideo_labels::geometry::BoxPx;
use egovideo_labels::hands::{
    default_model_dir, HandBox, HandDetector, HandError, PalmOnnxDetector, PALM_FULL, PALM_LITE,
};
use egovideo_labels::narrations::read_narrations;
use egovideo_labels::output::CropWriter;
use egovideo_labels::pipeline::{Config, HandDetection, HandSource, Inputs, Pipeline};
use egovideo_labels::segment::grabcut::GrabCutSegmenter;
use opencv::core::{Mat, Scalar, Vector, CV_8UC3};

mod common;
use common::*;

const N: usize = 2016;
const ANCHOR: usize = 600; // stride-8 grid cell (12, 12): centre 12.5 / 24

/// A palm-shaped model: `input_1 [1, 192, 192, 3]` -> `classificators [1, 2016, 1]` (listed
/// first, to check outputs are told apart by shape) = constant logits + 8 * mean(input), and
/// `regressors [1, 2016, 18]` (constant). Anchor 600 holds a palm of side 0.1 centred at
/// (0.5, 0.5) with the wrist below and the middle-finger base above; its constant logit is -4.
fn write_palm_model(path: &Path) {
    let mut boxes = vec![0.0f32; N * 18];
    let off = (0.5 - 12.5 / 24.0) * 192.0; // -4 input pixels from the anchor to (0.5, 0.5)
    let r = &mut boxes[ANCHOR * 18..(ANCHOR + 1) * 18];
    r[0] = off;
    r[1] = off;
    r[2] = 19.2;
    r[3] = 19.2;
    r[4] = off; // keypoint 0 (wrist) at (0.5, 0.55)
    r[5] = off + 0.05 * 192.0;
    r[8] = off; // keypoint 2 (middle finger base) at (0.5, 0.45)
    r[9] = off - 0.05 * 192.0;
    let mut logits = vec![-20.0f32; N];
    logits[ANCHOR] = -4.0;
    let m = model(
        &[
            node(
                "ReduceMean",
                &["input_1"],
                &["mean"],
                &[attr_int("keepdims", 0)],
            ),
            node("Mul", &["mean", "eight"], &["lift"], &[]),
            node("Add", &["logits", "lift"], &["classificators"], &[]),
            node("Identity", &["boxes"], &["regressors"], &[]),
        ],
        &[
            tensor_f32("eight", &[], &[8.0]),
            tensor_f32("logits", &[1, N as i64, 1], &logits),
            tensor_f32("boxes", &[1, N as i64, 18], &boxes),
        ],
        &[value_info(
            "input_1",
            1,
            &[Some(1), Some(192), Some(192), Some(3)],
        )],
        &[
            value_info("classificators", 1, &[Some(1), Some(N as i64), Some(1)]),
            value_info("regressors", 1, &[Some(1), Some(N as i64), Some(18)]),
        ],
    );
    std::fs::write(path, m).unwrap();
}

fn grey(w: i32, h: i32, v: f64) -> Mat {
    Mat::new_rows_cols_with_default(h, w, CV_8UC3, Scalar::all(v)).unwrap()
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

#[test]
fn palm_model_through_ort_gives_the_known_hand_box() {
    require_runtime();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("palm.onnx");
    write_palm_model(&p);
    let mut det = PalmOnnxDetector::load(&p).unwrap();
    // a white 640 x 360 frame: 192 x 108 of 1.0 and 2 x 42 rows of black padding (0): mean
    // 0.5625, logit -4 + 4.5 (scaling to [-1, 1] with -1 padding would give a mean of 0.125,
    // logit -3: no hand)
    let hands = det.detect(&grey(640, 360, 255.0)).unwrap();
    assert_eq!(hands.len(), 1, "{hands:?}");
    let h = &hands[0];
    assert!((h.score - sigmoid(0.5)).abs() < 1e-3, "score {}", h.score);
    // the palm is 64 px at the frame centre; the hand box is shifted 32 px up, side 128
    let want = BoxPx::new(256.0, 84.0, 384.0, 212.0);
    for (a, b) in [
        (h.bbox.x0, want.x0),
        (h.bbox.y0, want.y0),
        (h.bbox.x1, want.x1),
        (h.bbox.y1, want.y1),
    ] {
        assert!((a - b).abs() < 0.05, "{:?} vs {want:?}", h.bbox);
    }
    assert_eq!(h.keypoints.len(), 7);
    assert!((h.keypoints[0].x - 320.0).abs() < 0.05 && (h.keypoints[0].y - 212.0).abs() < 0.05);
    // a black frame: mean 0, logit -4: nothing
    assert!(det.detect(&grey(640, 360, 0.0)).unwrap().is_empty());
    // a file that is not a palm model is refused with its path
    let bad = dir.path().join("bad.onnx");
    std::fs::write(&bad, b"not onnx").unwrap();
    let err = PalmOnnxDetector::load(&bad)
        .err()
        .expect("refused")
        .to_string();
    assert!(err.contains("bad.onnx"), "{err}");
    let err = PalmOnnxDetector::from_dir(dir.path().join("none").as_path())
        .err()
        .expect("refused")
        .to_string();
    assert!(err.contains("scripts/hand_models.sh"), "{err}");
}

const HEADER: &str = "narration_id,participant_id,video_id,narration_timestamp,start_timestamp,stop_timestamp,start_frame,stop_frame,narration,verb,verb_class,noun,noun_class,all_nouns,all_noun_classes\n";

/// A detector that finds one hand, over the left part of the frame, from frame 3 on.
struct Scripted {
    calls: usize,
}
impl HandDetector for Scripted {
    fn name(&self) -> &str {
        "scripted"
    }
    fn detect(&mut self, image: &Mat) -> Result<Vec<HandBox>, HandError> {
        use opencv::prelude::*;
        self.calls += 1;
        // frames 1-2 are darker
        let v = image.at_2d::<opencv::core::Vec3b>(0, 0)?[0];
        if v < 100 {
            return Ok(vec![]);
        }
        Ok(vec![HandBox {
            bbox: BoxPx::new(16.0, 12.0, 40.0, 36.0),
            score: 0.9,
            keypoints: vec![],
        }])
    }
}

#[test]
fn detected_hands_fill_a_file_with_objects_only() {
    let root = tempfile::tempdir().unwrap();
    let frames = root.path().join("frames");
    let dets = root.path().join("detections");
    std::fs::create_dir_all(&dets).unwrap();
    for v in ["V1", "V2"] {
        std::fs::create_dir_all(frames.join(v)).unwrap();
        for n in 1..=5u32 {
            let m = grey(80, 60, if n < 3 { 60.0 } else { 150.0 });
            let path = frames.join(v).join(format!("frame_{n:010}.png"));
            assert!(opencv::imgcodecs::imwrite(&path, &m, &Vector::new()).unwrap());
        }
    }
    // V1: objects only (the knife at 0.3..0.7); V2: no detections file at all
    let lines: String = (1..=5)
        .map(|n| {
            format!(
                r#"{{"video_id":"V1","frame_number":{n},"objects":[{{"bbox":{{"left":0.3,"top":0.3,"right":0.7,"bottom":0.7}},"score":0.8}}]}}"#
            ) + "\n"
        })
        .collect();
    std::fs::write(dets.join("V1.jsonl"), lines).unwrap();
    let csv = format!(
        "{HEADER}a,P01,V1,t,t,t,3,5,take knife,take,0,knife,0,['knife'],[0]\n\
         b,P01,V2,t,t,t,3,5,take knife,take,0,knife,0,['knife'],[0]\n"
    );
    let path = root.path().join("narrations.csv");
    std::fs::write(&path, csv).unwrap();
    let narrations = read_narrations(&path).unwrap();
    let mut seg = GrabCutSegmenter::default();
    let mut writer =
        CropWriter::create(&root.path().join("out"), 224, serde_json::json!({})).unwrap();
    let inputs = Inputs {
        frames: &frames,
        detections: Some(&dets),
        narrations: &narrations,
    };
    let hands = HandDetection::with_detector(HandSource::Auto, Box::new(Scripted { calls: 0 }));
    let report = Pipeline::new(Config::default(), &mut seg)
        .with_hands(hands)
        .run(&inputs, &mut writer, false);
    writer.finish().unwrap();
    // V2 has no object boxes: dropped at selection, saying why
    let sel = &report.steps["select clip"];
    assert_eq!(sel.dropped.len(), 1, "{sel:?}");
    let (reason, n) = sel.dropped.iter().next().unwrap();
    assert!(reason.contains("object boxes must come from the detections file") && *n == 1);
    // V1: the detector's hand overlaps the knife box from frame 3 on: contact at the clip start
    let c = &report.steps["contact frame"];
    assert_eq!((c.entered, c.kept), (1, 1), "{c:?}");
    assert_eq!(report.steps["hand mask"].entered, 1);
}

#[test]
#[ignore = "needs MediaPipe's palm model converted by scripts/hand_models.sh (not in CI): cargo test -p egovideo_labels -- --ignored"]
fn real_mediapipe_palm_model_when_converted() {
    let dir = default_model_dir();
    assert!(
        dir.join(PALM_FULL).is_file() || dir.join(PALM_LITE).is_file(),
        "no {PALM_FULL} or {PALM_LITE} in {} (run scripts/hand_models.sh)",
        dir.display()
    );
    require_runtime();
    for name in [PALM_FULL, PALM_LITE] {
        let p = dir.join(name);
        if !p.is_file() {
            continue;
        }
        // loads: one [1, 192, 192, 3] input, outputs of 2016 rows (checked on every frame)
        let mut det = PalmOnnxDetector::load(&p).unwrap();
        // flat grey and black frames hold no hand (uniform noise is no test: it can drive the
        // model's logits into the thousands)
        for v in [128.0, 0.0] {
            let (palms, _) = det.palms(&grey(640, 360, v)).unwrap();
            assert!(palms.is_empty(), "{name}: {palms:?}");
        }
        // with no score threshold, every anchor decodes to a finite box
        det.params.min_score = 0.0;
        let (all, _) = det.palms(&grey(640, 360, 128.0)).unwrap();
        assert!(!all.is_empty());
        assert!(all
            .iter()
            .all(|p| p.cx.is_finite() && p.w.is_finite() && p.score.is_finite()));
        eprintln!(
            "{name}: best score on a grey frame {:.3}",
            all.iter().map(|p| p.score).fold(0.0f32, f32::max)
        );
    }
}
