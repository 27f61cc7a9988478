//! Target recognition: the shipped classifier (golden outputs, sim-rendered fixtures), the
//! open-vocabulary loader on a tiny generated model, and the typed errors.
//!
//! ONNX Runtime comes from `$AFFGRASP_VENV` (scripts/test.sh sets it) or `$ORT_DYLIB_PATH`.

use std::path::{Path, PathBuf};

use affgrasp_core::rgbd_crop::{crop_rgbd, PixelBox};
use affgrasp_fixtures::{iou, Fixture};
use detector::proposals::{propose, ProposalParams};
use detector::recognition::{
    onnx_runtime_library, OpenVocabDetector, Precision, RecognitionError, RgbImage, TargetDetector,
    TargetRecognizer,
};
use detector::recognizer::{Recognizer, RecognizerKind};

fn model_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("models")
        .join("target_classifier")
}

fn open_vocab_dir() -> PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/open_vocab_tiny")
}

fn require_runtime() {
    if let Err(e) = onnx_runtime_library() {
        panic!("{e} (run the tests through scripts/test.sh, which sets AFFGRASP_VENV)");
    }
}

fn recognizer() -> TargetRecognizer {
    require_runtime();
    TargetRecognizer::load(model_dir()).unwrap()
}

fn read_rgb_png(path: &Path) -> (u32, u32, Vec<u8>) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap();
    let mut buf = vec![0u8; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

fn metadata() -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(model_dir().join("metadata.json")).unwrap())
        .unwrap()
}

#[test]
fn golden_outputs_match_python() {
    check_golden(&mut recognizer(), &metadata()["golden"], 1e-4);
}

/// What the node does at start-up: warming up leaves the answers as a fresh session gives them.
#[test]
fn warm_up_leaves_the_scores_unchanged() {
    require_runtime();
    for precision in [Precision::Int8, Precision::Fp32] {
        let mut cold = TargetRecognizer::load_with(model_dir(), 1, precision).unwrap();
        let mut warm = TargetRecognizer::load_with(model_dir(), 1, precision).unwrap();
        warm.warm_up(3).unwrap();
        let golden = metadata()["golden"].clone();
        let (_, _, rgb) = read_rgb_png(&model_dir().join(golden[0]["crop"].as_str().unwrap()));
        let crops = [rgb.as_slice(), rgb.as_slice()];
        assert_eq!(
            cold.classify_rgb(&crops).unwrap(),
            warm.classify_rgb(&crops).unwrap(),
            "{precision}"
        );
    }
}

/// The int8 file (what the node runs by default) against its own golden logits from Python's
/// onnxruntime, and its accuracy beside the fp32 file's as the quantiser measured it.
#[test]
fn int8_golden_outputs_match_python() {
    require_runtime();
    let meta = metadata();
    let mut rec = TargetRecognizer::load_with(model_dir(), 1, Precision::Int8).unwrap();
    // int8 kernels differ between CPUs (VNNI or not): the file's own tolerance
    let tol = meta["int8"]["golden_tolerance"].as_f64().unwrap() as f32;
    assert!(tol <= 0.05, "int8 golden tolerance {tol}");
    check_golden(&mut rec, &meta["int8"]["golden"], tol);
    let acc = &meta["int8"]["accuracy"];
    let (fp32, int8) = (acc["fp32"].as_f64().unwrap(), acc["int8"].as_f64().unwrap());
    println!(
        "held-out accuracy fp32 {fp32}, int8 {int8} on {} crops",
        acc["n"]
    );
    assert!(
        int8 >= fp32 - 0.02,
        "int8 accuracy {int8} is more than 2 points below fp32 {fp32}"
    );
    // a directory without an int8 file: a clear error, not the fp32 file instead
    let tmp = tempfile::tempdir().unwrap();
    let mut m = meta.clone();
    m.as_object_mut().unwrap().remove("int8");
    std::fs::write(tmp.path().join("metadata.json"), m.to_string()).unwrap();
    std::fs::copy(
        model_dir().join("target_classifier.onnx"),
        tmp.path().join("target_classifier.onnx"),
    )
    .unwrap();
    let err = TargetRecognizer::load_with(tmp.path(), 1, Precision::Int8).unwrap_err();
    assert!(matches!(err, RecognitionError::Metadata { .. }), "{err}");
    assert!(err.to_string().contains("no `int8` model"), "{err}");
    assert!(TargetRecognizer::load_with(tmp.path(), 1, Precision::Fp32).is_ok());
}

fn check_golden(rec: &mut TargetRecognizer, golden: &serde_json::Value, tolerance: f32) {
    let golden = golden.as_array().unwrap();
    assert!(!golden.is_empty());
    let crops: Vec<Vec<u8>> = golden
        .iter()
        .map(|g| {
            let (w, h, rgb) = read_rgb_png(&model_dir().join(g["crop"].as_str().unwrap()));
            assert_eq!((w, h), (224, 224));
            rgb
        })
        .collect();
    let refs: Vec<&[u8]> = crops.iter().map(|c| c.as_slice()).collect();
    let logits = rec.logits(&rec.preprocess(&refs).unwrap()).unwrap();
    let mut worst = 0f32;
    for (k, g) in golden.iter().enumerate() {
        let want: Vec<f32> = serde_json::from_value(g["logits"].clone()).unwrap();
        assert_eq!(want.len(), rec.classes().len());
        for (a, b) in logits.row(k).iter().zip(&want) {
            worst = worst.max((a - b).abs());
        }
    }
    println!("golden max |diff| = {worst:e}");
    assert!(worst < tolerance, "golden logits differ by {worst}");
    // scores: softmax of the logits, the golden class on top, batched = one by one
    let scores = rec.classify_rgb(&refs).unwrap();
    for (k, g) in golden.iter().enumerate() {
        let sum: f32 = scores[k].iter().map(|(_, p)| p).sum();
        assert!((sum - 1.0).abs() < 1e-4);
        let top = scores[k].iter().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
        assert_eq!(top.0, g["class"].as_str().unwrap());
        let single = rec.classify_rgb(&refs[k..k + 1]).unwrap();
        for ((_, a), (_, b)) in single[0].iter().zip(&scores[k]) {
            assert!((a - b).abs() < 1e-5);
        }
    }
    assert!(rec.classify(&[]).unwrap().is_empty());
}

/// Proposals of a fixture scene, and for each the instance it covers best (IoU of masks).
fn scene_proposals(fx: &Fixture) -> Vec<(PixelBox, String)> {
    let props = propose(
        &fx.depth,
        &fx.camera,
        &fx.camera_in_base,
        Some(&fx.robot_mask()),
        &ProposalParams::default(),
    )
    .unwrap();
    let (w, h) = (fx.camera.width, fx.camera.height);
    props
        .iter()
        .map(|p| {
            let m = p.full_mask(w, h);
            let best = fx
                .instances()
                .into_iter()
                .map(|i| (iou(&m, &fx.instance_mask(&i)), i))
                .fold((0.0, String::new()), |a, b| if b.0 > a.0 { b } else { a });
            (p.bbox, best.1)
        })
        .collect()
}

fn check_targets(scene: &str, expected: &[(&str, &str)], absent: &[&str]) {
    let mut rec = recognizer();
    let fx = Fixture::load(scene);
    let props = scene_proposals(&fx);
    let boxes: Vec<PixelBox> = props.iter().map(|p| p.0).collect();
    let image = RgbImage {
        rgb: &fx.rgb,
        width: fx.camera.width,
        height: fx.camera.height,
    };
    // what the classifier calls every proposal (printed for the record)
    let crops = rec.crops(&image, &boxes).unwrap();
    let scores = rec.classify(&crops).unwrap();
    for ((_, inst), s) in props.iter().zip(&scores) {
        let top = s.iter().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
        println!("{scene}: {inst}: {} ({:.3})", top.0, top.1);
    }
    for (word, instance) in expected {
        let m = rec
            .find_target(&image, &boxes, word)
            .unwrap()
            .unwrap_or_else(|| panic!("{scene}: {word:?} not found"));
        let p = m.proposal.unwrap();
        println!(
            "{scene}: {word:?} -> {} {:.3} ({})",
            m.label, m.score, props[p].1
        );
        assert_eq!(
            props[p].1, *instance,
            "{scene}: {word:?} named the wrong object"
        );
        assert_eq!(m.bbox, boxes[p]);
        assert!(m.score >= rec.threshold);
    }
    for word in absent {
        let m = rec.find_target(&image, &boxes, word).unwrap();
        assert!(m.is_none(), "{scene}: {word:?} matched {m:?}");
    }
}

#[test]
fn knife_cake_names_the_cake_and_the_knife() {
    check_targets(
        "knife_cake",
        &[
            ("cake", "cake_1"),
            ("the cake", "cake_1"),
            ("knife", "knife_1"),
            ("hand me the knife", "knife_1"),
        ],
        &["unicorn", "", "hammer"],
    );
}

#[test]
fn hammer_nail_names_the_nail_and_the_hammer() {
    check_targets(
        "hammer_nail",
        &[
            ("nail", "board_1"),
            ("board_with_nail", "board_1"),
            ("hammer", "hammer_1"),
            ("spoon", "spoon_1"),
        ],
        &["giraffe", "cake"],
    );
}

#[test]
fn clutter_names_the_bowl_and_the_tools() {
    check_targets(
        "clutter",
        &[
            ("bowl", "bowl_1"),
            ("soup", "bowl_1"),
            ("scissors", "scissors_1"),
            ("ladle", "ladle_1"),
        ],
        &["teapot"],
    );
}

#[test]
fn crops_from_the_recognizer_follow_the_crop_rule() {
    let rec = recognizer();
    let fx = Fixture::load("knife_cake");
    let b = PixelBox {
        x: 300,
        y: 200,
        w: 50,
        h: 30,
    };
    let image = RgbImage {
        rgb: &fx.rgb,
        width: fx.camera.width,
        height: fx.camera.height,
    };
    let a = &rec.crops(&image, &[b]).unwrap()[0];
    let direct = crop_rgbd(&fx.rgb, None, 640, 480, b, rec.crop_params()).unwrap();
    assert_eq!(a, &direct);
    assert_eq!(rec.crop_params().size, 224);
    // a wrong-sized image or crop is a typed error
    let bad = RgbImage {
        rgb: &fx.rgb[1..],
        width: 640,
        height: 480,
    };
    assert!(matches!(
        rec.crops(&bad, &[b]),
        Err(RecognitionError::ImageSize { .. })
    ));
    assert!(matches!(
        rec.preprocess(&[&[0u8; 10][..]]),
        Err(RecognitionError::CropSize { index: 0, .. })
    ));
}

fn copy_dir(from: &Path, to: &Path) {
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

#[test]
fn missing_or_corrupt_models_are_typed_errors() {
    require_runtime();
    let tmp = tempfile::tempdir().unwrap();
    // no metadata at all
    let err = TargetRecognizer::load(tmp.path()).unwrap_err();
    assert!(matches!(err, RecognitionError::MissingFile { .. }), "{err}");
    assert!(err.to_string().contains("metadata.json"), "{err}");
    // metadata but no model file
    std::fs::copy(
        model_dir().join("metadata.json"),
        tmp.path().join("metadata.json"),
    )
    .unwrap();
    let err = TargetRecognizer::load(tmp.path()).unwrap_err();
    assert!(matches!(err, RecognitionError::MissingFile { .. }), "{err}");
    assert!(err.to_string().contains("target_classifier.onnx"), "{err}");
    // a model file that is not ONNX
    std::fs::write(
        tmp.path().join("target_classifier.onnx"),
        b"this is not a protobuf",
    )
    .unwrap();
    let err = TargetRecognizer::load(tmp.path()).unwrap_err();
    assert!(matches!(err, RecognitionError::Model { .. }), "{err}");
    // corrupt metadata
    std::fs::write(tmp.path().join("metadata.json"), b"{\"schema\": ").unwrap();
    let err = TargetRecognizer::load(tmp.path()).unwrap_err();
    assert!(matches!(err, RecognitionError::Metadata { .. }), "{err}");
    // a valid model that is not the classifier (the open-vocabulary toy) under the classifier's metadata
    let meta = std::fs::read_to_string(model_dir().join("metadata.json")).unwrap();
    std::fs::write(tmp.path().join("metadata.json"), meta).unwrap();
    std::fs::copy(
        open_vocab_dir().join("model.onnx"),
        tmp.path().join("target_classifier.onnx"),
    )
    .unwrap();
    let err = TargetRecognizer::load(tmp.path()).unwrap_err();
    assert!(matches!(err, RecognitionError::Mismatch { .. }), "{err}");
    // open-vocabulary: missing config, corrupt model
    let tmp2 = tempfile::tempdir().unwrap();
    assert!(matches!(
        OpenVocabDetector::load(tmp2.path()),
        Err(RecognitionError::MissingFile { .. })
    ));
    copy_dir(&open_vocab_dir(), tmp2.path());
    std::fs::write(tmp2.path().join("model.onnx"), [0u8, 1, 2, 3]).unwrap();
    assert!(matches!(
        OpenVocabDetector::load(tmp2.path()),
        Err(RecognitionError::Model { .. })
    ));
}

/// A 64x48 image: red top-right quadrant, green bottom-left, the rest grey.
fn quadrant_image() -> Vec<u8> {
    let (w, h) = (64usize, 48usize);
    let mut rgb = vec![0u8; w * h * 3];
    for v in 0..h {
        for u in 0..w {
            let px = match (u >= w / 2, v >= h / 2) {
                (true, false) => [230, 10, 10],
                (false, true) => [10, 230, 10],
                _ => [60, 60, 60],
            };
            rgb[(v * w + u) * 3..(v * w + u) * 3 + 3].copy_from_slice(&px);
        }
    }
    rgb
}

#[test]
fn open_vocab_loader_runs_an_owlvit_style_model() {
    require_runtime();
    let mut det = OpenVocabDetector::load(open_vocab_dir()).unwrap();
    assert!(det.queries().any(|q| q == "red"));
    let rgb = quadrant_image();
    let image = RgbImage {
        rgb: &rgb,
        width: 64,
        height: 48,
    };
    let dets = det.detect(&image, &["red", "green", "blue"]).unwrap();
    assert_eq!(dets.len(), 2, "{dets:?}"); // red and green, each in its quadrant; nothing blue
    let red = dets.iter().find(|d| d.query == "red").unwrap();
    assert_eq!(
        red.pixel_box(64, 48),
        Some(PixelBox {
            x: 32,
            y: 0,
            w: 32,
            h: 24
        })
    );
    let green = dets.iter().find(|d| d.query == "green").unwrap();
    assert_eq!(green.pixel_box(64, 48).map(|b| (b.x, b.y)), Some((0, 24)));
    assert!(red.score > 0.5 && green.score > 0.5);

    // as a TargetDetector: the box is matched to the proposal it overlaps
    let proposals = [
        PixelBox {
            x: 2,
            y: 26,
            w: 28,
            h: 20,
        },
        PixelBox {
            x: 34,
            y: 2,
            w: 28,
            h: 20,
        },
    ];
    let m = det.find_target(&image, &proposals, "red").unwrap().unwrap();
    assert_eq!((m.proposal, m.label.as_str()), (Some(1), "red"));
    assert_eq!(m.bbox, proposals[1]);
    // a target word goes through the synonyms to the query table: "the cake" -> "cake"
    let m = det
        .find_target(&image, &proposals, "the cake")
        .unwrap()
        .unwrap();
    assert_eq!((m.proposal, m.label.as_str()), (Some(1), "cake"));
    // no overlapping proposal: the detector's own box
    let m = det
        .find_target(&image, &proposals[..1], "red")
        .unwrap()
        .unwrap();
    assert_eq!(m.proposal, None);
    assert_eq!(m.bbox.x, 32);
    // nothing blue, no query for purple
    assert_eq!(det.find_target(&image, &proposals, "blue").unwrap(), None);
    assert_eq!(det.find_target(&image, &proposals, "purple").unwrap(), None);
    assert!(matches!(
        det.detect(&image, &["purple"]),
        Err(RecognitionError::UnknownQuery(_))
    ));
}

#[test]
fn the_recognizer_parameter_picks_the_classifier_or_the_open_vocabulary_detector() {
    require_runtime();
    let load = |kind, dir: &Path| Recognizer::load(kind, dir, 1, Precision::Int8);
    let classifier = load(RecognizerKind::Classifier, &model_dir()).unwrap();
    assert!(matches!(classifier, Recognizer::Classifier { .. }));
    assert_eq!(classifier.describe(), "22 classes (int8 classifier)");
    let open = load(RecognizerKind::OpenVocab, &open_vocab_dir()).unwrap();
    let Recognizer::OpenVocab(det) = &open else {
        panic!("{open:?}")
    };
    let n = det.queries().count();
    assert!(
        open.describe()
            .starts_with(&format!("{n} queries (open-vocabulary detector: toy")),
        "{}",
        open.describe()
    );
    // each kind refuses the other's model directory, naming the file it looked for
    let e = load(RecognizerKind::OpenVocab, &model_dir()).unwrap_err();
    assert!(e.to_string().contains("open_vocab.json"), "{e}");
    let e = load(RecognizerKind::Classifier, &open_vocab_dir()).unwrap_err();
    assert!(e.to_string().contains("metadata.json"), "{e}");
}

#[test]
fn the_open_vocabulary_detector_names_each_proposal_and_finds_the_target() {
    require_runtime();
    let mut rec = Recognizer::load(
        RecognizerKind::OpenVocab,
        &open_vocab_dir(),
        1,
        Precision::Int8,
    )
    .unwrap();
    rec.warm_up(8).unwrap();
    let rgb = quadrant_image();
    let image = RgbImage {
        rgb: &rgb,
        width: 64,
        height: 48,
    };
    // proposals over the green quadrant, the red one, and the grey one
    let b = |x, y| PixelBox { x, y, w: 30, h: 22 };
    let boxes = [b(1, 25), b(33, 1), b(1, 1)];
    let labels = rec.label(&image, &boxes).unwrap();
    let top = |i: usize| {
        labels[i]
            .iter()
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(q, s)| (q.clone(), *s))
    };
    let (green, sg) = top(0).unwrap();
    let (red, sr) = top(1).unwrap();
    assert!(green == "green" && sg > 0.5, "{labels:?}");
    assert!((red == "red" || red == "cake") && sr > 0.5, "{labels:?}");
    assert_eq!(
        labels[2],
        vec![],
        "the grey quadrant scores no query: {labels:?}"
    );
    assert_eq!(rec.target(&image, &boxes, &labels, "red").unwrap(), Some(1));
    assert_eq!(
        rec.target(&image, &boxes, &labels, "green").unwrap(),
        Some(0)
    );
    assert_eq!(rec.target(&image, &boxes, &labels, "blue").unwrap(), None);
    assert_eq!(
        rec.target(&image, &boxes, &labels, "unicorn").unwrap(),
        None
    );
    // a damaged image is an error of the open-vocabulary detector, not a panic
    let bad = RgbImage {
        rgb: &rgb[..10],
        width: 64,
        height: 48,
    };
    let e = rec.label(&bad, &boxes).unwrap_err();
    assert!(
        e.to_string().starts_with("open-vocabulary detector: "),
        "{e}"
    );
}
