//! The shipped model through ort matches the golden outputs computed by onnxruntime in Python at
//! export time (fp32 within 1e-4; int8 within the tolerance below); the folder's default precision
//! is int8 and an explicit one is honoured; missing or corrupt models and metadata give typed
//! errors.
//!
//! Needs ONNX Runtime: AFFGRASP_VENV (scripts/setup.sh) or ORT_DYLIB_PATH.

use std::path::{Path, PathBuf};

use gat_segmenter::crops::{read_gray8, CropDataset};
use gat_segmenter::model::{
    decode, Crop, DepthMode, GatModel, GatOptions, ModelError, ModelMetadata, Precision,
    AFFORDANCES,
};

pub const SHIPPED: &str = "gat_mobilenetv2_sim_v5";

fn shipped_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("models")
        .join(SHIPPED)
}

fn read_f32(path: &Path) -> Vec<f32> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}

/// How far the int8 graphs may be from their goldens: integer arithmetic is exact, but ONNX
/// Runtime requantises in float with the CPU's own kernels (AVX2, AVX-512, VNNI), so a value on a
/// rounding boundary may move by one step on another machine and carry a little further.
const INT8_MAX_DIFF: f32 = 0.05;

fn check_golden(mode: DepthMode, precision: Precision, key: &str) {
    let dir = shipped_dir();
    let meta_json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("metadata.json")).expect("metadata"),
    )
    .expect("json");
    let golden = &meta_json["golden"];
    let stride = golden["stride"].as_u64().expect("stride") as usize;
    let out = &golden["outputs"][key];
    let shape: Vec<usize> = out["shape"]
        .as_array()
        .expect("shape")
        .iter()
        .map(|v| v.as_u64().expect("dim") as usize)
        .collect();
    let expected = read_f32(
        &dir.join("golden")
            .join(out["scores"].as_str().expect("scores file")),
    );
    assert_eq!(expected.len(), shape.iter().product::<usize>());

    let data = CropDataset::open(dir.join("golden")).expect("golden crops");
    let samples: Vec<_> = (0..data.len())
        .map(|i| data.load(i).expect("crop"))
        .collect();
    assert_eq!(samples.len(), shape[0]);
    let crops: Vec<Crop<'_>> = samples
        .iter()
        .map(|s| Crop {
            width: s.rgb.width,
            height: s.rgb.height,
            rgb: &s.rgb.data,
            depth: (mode == DepthMode::WithDepth).then_some(s.depth_m.as_slice()),
        })
        .collect();
    let opts = GatOptions {
        threads: 2,
        spinning: false,
        depth: mode,
        precision: Some(precision),
        runtime_library: None,
    };
    let mut model =
        GatModel::load(&dir, &opts).unwrap_or_else(|e| panic!("loading the shipped model: {e}"));
    assert_eq!(model.metadata().classes, AFFORDANCES);
    assert_eq!(model.precision(), precision);
    let (max_allowed, labels_per_mille) = match precision {
        Precision::Fp32 => (1e-4, 1),
        Precision::Int8 => (INT8_MAX_DIFF, 10),
    };
    let maps = model.infer(&crops).expect("inference");
    let (l, gh, gw) = (shape[1], shape[2], shape[3]);
    let mut max_diff = 0f32;
    for (b, m) in maps.iter().enumerate() {
        assert_eq!(
            (m.channels, m.height / stride, m.width / stride),
            (l, gh, gw)
        );
        for c in 0..l {
            for y in 0..gh {
                for x in 0..gw {
                    let got = m.data[(c * m.height + y * stride) * m.width + x * stride];
                    let want = expected[((b * l + c) * gh + y) * gw + x];
                    max_diff = max_diff.max((got - want).abs());
                }
            }
        }
        // decoded labels equal the golden ones except where a score sits within 1e-4 of tau
        let labels = model.decode(m);
        let want = read_gray8(
            &dir.join("golden")
                .join(out["labels"][b].as_str().expect("labels file")),
        )
        .expect("png");
        let differ = labels
            .data
            .iter()
            .zip(&want.data)
            .filter(|(a, b)| a != b)
            .count();
        assert!(
            differ * 1000 <= labels_per_mille * labels.data.len(),
            "{key}, crop {b}: {differ} labels differ from the golden ones"
        );
    }
    assert!(
        max_diff <= max_allowed,
        "{key}: max |ort - golden| = {max_diff}"
    );
    println!("{key}: max |ort - golden| = {max_diff:e}");
}

#[test]
fn golden_outputs_with_depth_injector() {
    check_golden(DepthMode::WithDepth, Precision::Fp32, "with_depth");
}

#[test]
fn golden_outputs_without_depth_injector() {
    check_golden(DepthMode::NoDepth, Precision::Fp32, "no_depth");
}

#[test]
fn golden_outputs_int8_with_depth_injector() {
    check_golden(DepthMode::WithDepth, Precision::Int8, "with_depth_int8");
}

#[test]
fn golden_outputs_int8_without_depth_injector() {
    check_golden(DepthMode::NoDepth, Precision::Int8, "no_depth_int8");
}

#[test]
fn the_folder_default_is_int8_and_an_explicit_precision_wins() {
    let load = |precision| {
        GatModel::load(
            shipped_dir(),
            &GatOptions {
                threads: 1,
                precision,
                ..GatOptions::default()
            },
        )
        .expect("shipped model")
    };
    let default = load(None);
    assert_eq!(default.precision(), Precision::Int8);
    assert!(default.model_path().ends_with("model_int8.onnx"));
    let fp32 = load(Some(Precision::Fp32));
    assert!(fp32.model_path().ends_with("model.onnx"));

    // the two agree on the golden crops' decoded labels but for a few boundary pixels
    let data =
        gat_segmenter::crops::CropDataset::open(shipped_dir().join("golden")).expect("crops");
    let s = data.load(0).expect("crop");
    let crop = Crop {
        width: s.rgb.width,
        height: s.rgb.height,
        rgb: &s.rgb.data,
        depth: Some(&s.depth_m),
    };
    let (mut a, mut b) = (default, fp32);
    let sa = a.infer(&[crop]).expect("int8");
    let sb = b.infer(&[crop]).expect("fp32");
    let (la, lb) = (a.decode(&sa[0]), b.decode(&sb[0]));
    let same = la.data.iter().zip(&lb.data).filter(|(x, y)| x == y).count();
    assert!(
        same * 100 >= 98 * la.data.len(),
        "int8 and fp32 labels agree on {same} of {} pixels",
        la.data.len()
    );
}

#[test]
fn a_missing_int8_file_names_the_quantize_step() {
    let tmp = tempfile::tempdir().expect("tempdir");
    copy_model(tmp.path());
    let text = std::fs::read_to_string(shipped_dir().join("metadata.json")).expect("read");
    let mut v: serde_json::Value = serde_json::from_str(&text).expect("json");
    v["files"]
        .as_object_mut()
        .expect("files")
        .remove("no_depth_int8");
    std::fs::write(tmp.path().join("metadata.json"), v.to_string()).expect("write");
    let opts = GatOptions {
        depth: DepthMode::NoDepth,
        ..GatOptions::default()
    };
    let e = GatModel::load(tmp.path(), &opts).unwrap_err();
    assert!(
        matches!(e, ModelError::BadMetadata { ref reason, .. }
            if reason.contains("no_depth_int8") && reason.contains("gat_training quantize")),
        "{e}"
    );
    // a default precision with no file of it at all is refused when the metadata is read
    v["files"]
        .as_object_mut()
        .expect("files")
        .remove("with_depth_int8");
    std::fs::write(tmp.path().join("metadata.json"), v.to_string()).expect("write");
    let e = GatModel::load(tmp.path(), &GatOptions::default()).unwrap_err();
    assert!(
        matches!(e, ModelError::BadMetadata { ref reason, .. } if reason.contains("precision int8")),
        "{e}"
    );
}

#[test]
fn warm_up_leaves_the_outputs_unchanged() {
    let opts = GatOptions {
        threads: 1,
        spinning: false,
        depth: DepthMode::WithDepth,
        precision: None,
        runtime_library: None,
    };
    let (w, h) = (224usize, 224usize);
    let rgb: Vec<u8> = (0..w * h * 3).map(|i| (i * 7 % 251) as u8).collect();
    let depth: Vec<f32> = (0..w * h).map(|i| 0.6 + 0.001 * (i % w) as f32).collect();
    let crop = Crop {
        width: w,
        height: h,
        rgb: &rgb,
        depth: Some(&depth),
    };
    let mut cold = GatModel::load(shipped_dir(), &opts).expect("shipped model");
    let mut warm = GatModel::load(shipped_dir(), &opts).expect("shipped model");
    warm.warm_up(3).expect("warm-up");
    let a = cold.infer(&[crop, crop]).expect("inference");
    let b = warm.infer(&[crop, crop]).expect("inference");
    assert_eq!(a, b, "a warmed-up model must answer as a fresh one");
    let mut rgb_only = GatModel::load(
        shipped_dir(),
        &GatOptions {
            depth: DepthMode::NoDepth,
            ..opts
        },
    )
    .expect("shipped model");
    rgb_only.warm_up(2).expect("warm-up without depth");
}

#[test]
fn crops_of_another_size_are_resized_both_ways() {
    let opts = GatOptions {
        threads: 1,
        spinning: false,
        depth: DepthMode::NoDepth,
        precision: None,
        runtime_library: None,
    };
    let mut model = GatModel::load(shipped_dir(), &opts).expect("shipped model");
    let (w, h) = (150usize, 120usize);
    let rgb: Vec<u8> = (0..w * h * 3).map(|i| (i % 253) as u8).collect();
    let maps = model
        .infer(&[Crop {
            width: w,
            height: h,
            rgb: &rgb,
            depth: None,
        }])
        .expect("inference");
    assert_eq!((maps[0].channels, maps[0].height, maps[0].width), (8, h, w));
    assert!(maps[0]
        .data
        .iter()
        .all(|v| v.is_finite() && (0.0..=1.0).contains(v)));
    let labels = decode(&maps[0], 0.7, false);
    assert_eq!(labels.data.len(), w * h);
}

#[test]
fn bad_crops_are_errors_not_panics() {
    let opts = GatOptions {
        threads: 1,
        spinning: false,
        depth: DepthMode::WithDepth,
        precision: None,
        runtime_library: None,
    };
    let mut model = GatModel::load(shipped_dir(), &opts).expect("shipped model");
    let rgb = vec![0u8; 10];
    let e = model
        .infer(&[Crop {
            width: 4,
            height: 4,
            rgb: &rgb,
            depth: None,
        }])
        .unwrap_err();
    assert!(matches!(e, ModelError::BadInput(_)), "{e}");
    let rgb = vec![0u8; 4 * 4 * 3];
    let e = model
        .infer(&[Crop {
            width: 4,
            height: 4,
            rgb: &rgb,
            depth: None,
        }])
        .unwrap_err();
    assert!(
        matches!(e, ModelError::BadInput(ref m) if m.contains("no depth")),
        "{e}"
    );
}

/// The float graphs, which the typed-error tests below load (`precision: fp32`).
const FP32: GatOptions = GatOptions {
    threads: 2,
    spinning: false,
    depth: DepthMode::WithDepth,
    precision: Some(Precision::Fp32),
    runtime_library: None,
};

fn copy_model(dst: &Path) {
    let src = shipped_dir();
    for f in ["metadata.json", "model.onnx", "model_no_depth.onnx"] {
        std::fs::copy(src.join(f), dst.join(f)).expect("copy");
    }
}

#[test]
fn missing_model_folder_and_files_are_typed_errors() {
    let opts = FP32;
    let e = GatModel::load("/nonexistent/gat_model", &opts).unwrap_err();
    assert!(matches!(e, ModelError::MissingDir(_)), "{e}");

    let tmp = tempfile::tempdir().expect("tempdir");
    let e = GatModel::load(tmp.path(), &opts).unwrap_err();
    assert!(
        matches!(e, ModelError::MissingFile(ref p) if p.ends_with("metadata.json")),
        "{e}"
    );

    copy_model(tmp.path());
    std::fs::remove_file(tmp.path().join("model.onnx")).expect("rm");
    let e = GatModel::load(tmp.path(), &opts).unwrap_err();
    assert!(
        matches!(e, ModelError::MissingFile(ref p) if p.ends_with("model.onnx")),
        "{e}"
    );
}

#[test]
fn corrupt_metadata_is_a_typed_error() {
    let opts = FP32;
    let tmp = tempfile::tempdir().expect("tempdir");
    copy_model(tmp.path());
    std::fs::write(tmp.path().join("metadata.json"), "{ not json").expect("write");
    let e = GatModel::load(tmp.path(), &opts).unwrap_err();
    assert!(matches!(e, ModelError::BadMetadata { .. }), "{e}");

    let text = std::fs::read_to_string(shipped_dir().join("metadata.json")).expect("read");
    let mut v: serde_json::Value = serde_json::from_str(&text).expect("json");
    v["tau"] = serde_json::json!(3.0);
    std::fs::write(tmp.path().join("metadata.json"), v.to_string()).expect("write");
    let e = GatModel::load(tmp.path(), &opts).unwrap_err();
    assert!(
        matches!(e, ModelError::BadMetadata { ref reason, .. } if reason.contains("tau")),
        "{e}"
    );

    // metadata whose input names the graph does not have
    let mut v: serde_json::Value = serde_json::from_str(&text).expect("json");
    v["depth"]["input"] = serde_json::json!("depth_m");
    std::fs::write(tmp.path().join("metadata.json"), v.to_string()).expect("write");
    let e = GatModel::load(tmp.path(), &opts).unwrap_err();
    assert!(matches!(e, ModelError::Signature { .. }), "{e}");
}

#[test]
fn corrupt_onnx_file_is_a_typed_error() {
    let opts = FP32;
    let tmp = tempfile::tempdir().expect("tempdir");
    copy_model(tmp.path());
    std::fs::write(tmp.path().join("model.onnx"), b"this is not an ONNX model").expect("write");
    let e = GatModel::load(tmp.path(), &opts).unwrap_err();
    assert!(matches!(e, ModelError::Session { .. }), "{e}");
    // truncated
    let bytes = std::fs::read(shipped_dir().join("model.onnx")).expect("read");
    std::fs::write(tmp.path().join("model.onnx"), &bytes[..bytes.len() / 3]).expect("write");
    let e = GatModel::load(tmp.path(), &opts).unwrap_err();
    assert!(matches!(e, ModelError::Session { .. }), "{e}");
}

#[test]
fn metadata_of_the_shipped_model_reads() {
    let m = ModelMetadata::read(&shipped_dir().join("metadata.json")).expect("metadata");
    assert_eq!(m.input_size, [224, 224]);
    assert!(!m.background_channel);
    assert!((m.tau - 0.6).abs() < 1e-6); // chosen on the validation split (`gat_training tau`)
    assert!(m.files.with_depth.is_some() && m.files.no_depth.is_some());
    assert!(m.files.with_depth_int8.is_some() && m.files.no_depth_int8.is_some());
    assert_eq!(m.precision, Precision::Int8);
}

/// The shipped model's card says what it learned from and gives its AED-sim numbers for the
/// graphs the cell runs (with the depth injector, fp32 and int8).
#[test]
fn the_shipped_models_card_says_what_it_learned_from_and_its_held_out_numbers() {
    let dir = shipped_dir();
    let meta = ModelMetadata::read(&dir.join("metadata.json")).expect("metadata");
    let card = meta.card.expect("a model card");
    assert!(
        card.learned_from.starts_with("ground-truth part masks")
            || card.learned_from.starts_with("video pseudo-labels"),
        "{}",
        card.learned_from
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("metadata.json")).unwrap()).unwrap();
    let aed = &json["card"]["evaluations"]["aed_sim"];
    for graph in ["fp32", "int8"] {
        let miou = aed[graph]["miou"].as_f64().unwrap_or(f64::NAN);
        assert!((0.0..=1.0).contains(&miou), "{graph}: {miou}");
        assert_eq!(aed[graph]["dataset_generator"]["domain"], "aed_sim");
        assert_eq!(aed[graph]["depth_injector"], true);
    }
    assert!(!json["card"]["seeds"].as_array().unwrap().is_empty());
}
