//! gat_eval on the shipped model's golden crops: the report's numbers are the right ones (they
//! agree with the predictions recorded for these crops when the model was exported, and with each
//! other), a perfect and a wrong ground truth score 1 and 0, the grid is written, and a clear error
//! comes without ONNX Runtime.
//!
//! Needs ONNX Runtime: AFFGRASP_VENV (scripts/setup.sh) or ORT_DYLIB_PATH.

use std::path::{Path, PathBuf};
use std::process::Command;

use gat_segmenter::crops::read_gray8;

/// Label classes including background (8 affordances + 0).
const N: usize = 9;
/// The report's mIoU and per-class IoU may differ this much from the ones computed from the
/// golden predictions: model_golden.rs lets up to 0.1 % of the decoded labels differ from them
/// (scores within 1e-4 of tau); on the machine this was written on they are identical.
const IOU_TOLERANCE: f64 = 2e-3;
/// mIoU of the shipped model on the two golden crops when this test was written (with and without
/// the depth injector), a tripwire should the golden predictions and the model change together.
const RECORDED_MIOU: [(bool, f64); 2] = [(true, 0.766_840_6), (false, 0.741_186_3)];

fn shipped_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("models")
        .join("gat_mobilenetv2_sim_v5")
}

fn golden_dir() -> PathBuf {
    shipped_dir().join("golden")
}

fn golden_ids() -> Vec<String> {
    let index: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(golden_dir().join("index.json")).expect("index.json"),
    )
    .expect("index json");
    index["samples"]
        .as_array()
        .expect("samples")
        .iter()
        .map(|s| s["id"].as_str().expect("id").to_string())
        .collect()
}

fn labels(path: &Path) -> Vec<u8> {
    read_gray8(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .data
}

/// The ground-truth labels of the golden crops `ids`.
fn golden_truth(ids: &[String]) -> Vec<Vec<u8>> {
    ids.iter()
        .map(|id| labels(&golden_dir().join("label").join(format!("{id}.png"))))
        .collect()
}

/// The golden predictions (decoded labels) of the fp32 graph recorded at export time for crop `id`.
fn golden_prediction(id: &str, depth: bool) -> Vec<u8> {
    golden_prediction_of(id, depth, "fp32")
}

fn golden_prediction_of(id: &str, depth: bool, precision: &str) -> Vec<u8> {
    let mode = if depth { "with_depth" } else { "no_depth" };
    let suffix = if precision == "fp32" { "" } else { "_int8" };
    labels(
        &golden_dir()
            .join("expected")
            .join(format!("labels_{mode}{suffix}_{id}.png")),
    )
}

/// Runs gat_eval (fp32) on `data` and returns its JSON report.
fn run_eval(data: &Path, depth: bool, out_dir: &Path, grid: Option<&Path>) -> serde_json::Value {
    run_eval_at(data, depth, "fp32", out_dir, grid)
}

fn run_eval_at(
    data: &Path,
    depth: bool,
    precision: &str,
    out_dir: &Path,
    grid: Option<&Path>,
) -> serde_json::Value {
    let json = out_dir.join("eval.json");
    let _ = std::fs::remove_file(&json);
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_gat_eval"));
    cmd.arg("--model")
        .arg(shipped_dir())
        .arg("--data")
        .arg(data)
        .arg("--json")
        .arg(&json)
        .args(["--threads", "1", "--precision", precision]);
    if !depth {
        cmd.arg("--no-depth");
    }
    if let Some(g) = grid {
        cmd.arg("--grid").arg(g);
    }
    let out = cmd.output().expect("run gat_eval");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "gat_eval failed: {stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("mean"), "{stdout}");
    serde_json::from_str(&std::fs::read_to_string(&json).expect("report")).expect("json")
}

/// The confusion matrix (rows ground truth, columns prediction) of label pairs.
fn confusion(pairs: &[(Vec<u8>, Vec<u8>)]) -> Vec<u64> {
    let mut cm = vec![0u64; N * N];
    for (gt, pred) in pairs {
        assert_eq!(gt.len(), pred.len());
        for (&g, &p) in gt.iter().zip(pred) {
            cm[usize::from(g) * N + usize::from(p)] += 1;
        }
    }
    cm
}

/// Per affordance class (1..N): IoU, None where the class has no ground-truth pixel; and their mean.
fn ious(cm: &[u64]) -> (Vec<Option<f64>>, f64) {
    let per: Vec<Option<f64>> = (1..N)
        .map(|k| {
            let tp = cm[k * N + k];
            let gt: u64 = (0..N).map(|p| cm[k * N + p]).sum();
            let pred: u64 = (0..N).map(|g| cm[g * N + k]).sum();
            (gt > 0).then(|| tp as f64 / (gt + pred - tp) as f64)
        })
        .collect();
    let occurring: Vec<f64> = per.iter().flatten().copied().collect();
    assert!(!occurring.is_empty(), "no affordance in the ground truth");
    let mean = occurring.iter().sum::<f64>() / occurring.len() as f64;
    (per, mean)
}

fn report_confusion(report: &serde_json::Value) -> Vec<u64> {
    let cm: Vec<u64> = report["confusion"]
        .as_array()
        .expect("confusion")
        .iter()
        .map(|v| v.as_u64().expect("count"))
        .collect();
    assert_eq!(cm.len(), N * N);
    cm
}

/// The report's own numbers agree with each other: the confusion matrix counts every pixel once,
/// its rows are the ground truth's pixel counts per class, the per-class pixel counts and IoUs are
/// its row/column sums and diagonal, and the mIoU is the mean over the classes present.
fn check_consistent(report: &serde_json::Value, gt: &[Vec<u8>]) {
    let cm = report_confusion(report);
    let pixels: usize = gt.iter().map(Vec::len).sum();
    assert_eq!(cm.iter().sum::<u64>(), pixels as u64, "every pixel once");
    let mut gt_counts = [0u64; N];
    for l in gt.iter().flatten() {
        gt_counts[usize::from(*l)] += 1;
    }
    for (k, &count) in gt_counts.iter().enumerate() {
        let row: u64 = (0..N).map(|p| cm[k * N + p]).sum();
        assert_eq!(row, count, "confusion row {k} vs the label PNGs");
    }
    let per_class = report["per_class"].as_array().expect("per_class");
    assert_eq!(per_class.len(), N - 1);
    let (iou, miou) = ious(&cm);
    for (i, c) in per_class.iter().enumerate() {
        let k = i + 1;
        let pred: u64 = (0..N).map(|g| cm[g * N + k]).sum();
        assert_eq!(c["gt_pixels"].as_u64(), Some(gt_counts[k]), "{c}");
        assert_eq!(c["pred_pixels"].as_u64(), Some(pred), "{c}");
        match iou[i] {
            Some(v) => {
                let got = c["iou"].as_f64().expect("iou of a present class");
                assert!(
                    (got - v).abs() < 1e-12,
                    "class {k}: iou {got}, confusion gives {v}"
                );
            }
            // a class neither in the ground truth nor predicted has no IoU (NaN, null in JSON)
            None if pred == 0 => assert!(c["iou"].is_null(), "{c}"),
            None => assert_eq!(c["iou"].as_f64(), Some(0.0), "{c}"),
        }
    }
    let got = report["miou"].as_f64().expect("miou");
    assert!(
        (got - miou).abs() < 1e-12,
        "miou {got}, per-class mean {miou}"
    );
}

/// A copy of the golden crops (rgb, depth, index) whose ground truth is `label(id)`.
fn dataset_with_labels(dir: &Path, label: impl Fn(&str) -> Vec<u8>) -> PathBuf {
    let data = dir.join("data");
    for sub in ["rgb", "depth", "label"] {
        std::fs::create_dir_all(data.join(sub)).expect("mkdir");
    }
    std::fs::copy(golden_dir().join("index.json"), data.join("index.json")).expect("index");
    for id in golden_ids() {
        for sub in ["rgb", "depth"] {
            let name = format!("{id}.png");
            std::fs::copy(
                golden_dir().join(sub).join(&name),
                data.join(sub).join(&name),
            )
            .expect("copy crop");
        }
        let gt = labels(&golden_dir().join("label").join(format!("{id}.png")));
        let new = label(&id);
        assert_eq!(new.len(), gt.len());
        let side = (gt.len() as f64).sqrt() as u32;
        assert_eq!((side * side) as usize, gt.len(), "square crops");
        let file =
            std::fs::File::create(data.join("label").join(format!("{id}.png"))).expect("png");
        let mut enc = png::Encoder::new(std::io::BufWriter::new(file), side, side);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().expect("png header");
        w.write_image_data(&new).expect("png data");
        w.finish().expect("png finish");
    }
    data
}

#[test]
fn gat_eval_reports_the_shipped_models_golden_scores_and_writes_a_grid() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let grid = tmp.path().join("grid.png");
    let ids = golden_ids();
    let gt = golden_truth(&ids);
    for depth in [true, false] {
        let report = run_eval(&golden_dir(), depth, tmp.path(), Some(&grid));
        assert_eq!(report["count"], ids.len());
        assert_eq!(report["depth_injector"], depth);
        check_consistent(&report, &gt);

        // the numbers the recorded golden predictions give against the same ground truth
        let pairs: Vec<(Vec<u8>, Vec<u8>)> = ids
            .iter()
            .zip(&gt)
            .map(|(id, g)| (g.clone(), golden_prediction(id, depth)))
            .collect();
        let want_cm = confusion(&pairs);
        let got_cm = report_confusion(&report);
        let l1: u64 = want_cm
            .iter()
            .zip(&got_cm)
            .map(|(a, b)| a.abs_diff(*b))
            .sum();
        let pixels: usize = gt.iter().map(Vec::len).sum();
        // each label that differs from the golden one moves one count: <= 0.1 % of the pixels
        assert!(
            l1 as usize * 1000 <= 2 * pixels,
            "depth {depth}: confusion differs from the golden predictions' by {l1} counts"
        );
        let (want_iou, want_miou) = ious(&want_cm);
        let miou = report["miou"].as_f64().expect("miou");
        assert!(
            (miou - want_miou).abs() <= IOU_TOLERANCE,
            "depth {depth}: mIoU {miou}, the golden predictions give {want_miou}"
        );
        for (i, w) in want_iou.iter().enumerate() {
            if let Some(w) = w {
                let got = report["per_class"][i]["iou"].as_f64().expect("iou");
                assert!(
                    (got - w).abs() <= IOU_TOLERANCE,
                    "class {}: {got} vs {w}",
                    i + 1
                );
            }
        }
        let recorded = RECORDED_MIOU
            .iter()
            .find(|(d, _)| *d == depth)
            .expect("recorded")
            .1;
        assert!(
            (miou - recorded).abs() <= IOU_TOLERANCE,
            "depth {depth}: mIoU {miou}, recorded {recorded}"
        );
        // a real score, not a degenerate one
        assert!(miou > 0.5 && miou < 0.99, "depth {depth}: mIoU {miou}");

        let png = std::fs::read(&grid).expect("grid");
        assert_eq!(&png[1..4], b"PNG");
        std::fs::remove_file(&grid).expect("remove grid");
    }
}

#[test]
fn gat_eval_runs_the_int8_graphs_and_reports_their_golden_predictions() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let ids = golden_ids();
    let gt = golden_truth(&ids);
    for depth in [true, false] {
        let report = run_eval_at(&golden_dir(), depth, "int8", tmp.path(), None);
        assert_eq!(report["precision"], "int8");
        assert!(report["model_file"]
            .as_str()
            .is_some_and(|f| f.ends_with("_int8.onnx")));
        check_consistent(&report, &gt);
        let pairs: Vec<(Vec<u8>, Vec<u8>)> = ids
            .iter()
            .zip(&gt)
            .map(|(id, g)| (g.clone(), golden_prediction_of(id, depth, "int8")))
            .collect();
        let (_, want_miou) = ious(&confusion(&pairs));
        let miou = report["miou"].as_f64().expect("miou");
        // model_golden.rs lets 1 % of the int8 labels differ across CPUs
        assert!(
            (miou - want_miou).abs() <= 10.0 * IOU_TOLERANCE,
            "depth {depth}: int8 mIoU {miou}, its golden predictions give {want_miou}"
        );
        // and within a point or two of the float graph's on these crops
        let fp32 = RECORDED_MIOU
            .iter()
            .find(|(d, _)| *d == depth)
            .expect("recorded")
            .1;
        assert!(
            (miou - fp32).abs() <= 0.03,
            "depth {depth}: int8 mIoU {miou}, fp32 {fp32}"
        );
    }
}

#[test]
fn gat_eval_scores_one_when_the_ground_truth_is_the_models_own_prediction() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = dataset_with_labels(tmp.path(), |id| golden_prediction(id, true));
    let report = run_eval(&data, true, tmp.path(), None);
    let gt: Vec<Vec<u8>> = golden_ids()
        .iter()
        .map(|id| golden_prediction(id, true))
        .collect();
    check_consistent(&report, &gt);
    let miou = report["miou"].as_f64().expect("miou");
    assert!(miou >= 1.0 - IOU_TOLERANCE, "mIoU {miou}");
    let present = report["per_class"]
        .as_array()
        .expect("per_class")
        .iter()
        .filter(|c| c["gt_pixels"].as_u64() > Some(0))
        .count();
    assert!(present >= 2, "{present} classes present");
}

#[test]
fn gat_eval_scores_zero_when_every_affordance_is_labelled_as_another() {
    // the golden predictions with each affordance k relabelled k + 1 (8 -> 1), background kept:
    // wherever the model predicts k the ground truth says another class
    let shift = |v: Vec<u8>| -> Vec<u8> {
        v.into_iter()
            .map(|l| if l == 0 { 0 } else { l % 8 + 1 })
            .collect()
    };
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = dataset_with_labels(tmp.path(), |id| shift(golden_prediction(id, true)));
    let report = run_eval(&data, true, tmp.path(), None);
    let gt: Vec<Vec<u8>> = golden_ids()
        .iter()
        .map(|id| shift(golden_prediction(id, true)))
        .collect();
    check_consistent(&report, &gt);
    let miou = report["miou"].as_f64().expect("miou");
    assert!(miou <= IOU_TOLERANCE, "mIoU {miou}");
    assert!(report["acc"].as_f64().expect("acc") <= IOU_TOLERANCE);
}

#[test]
fn gat_eval_without_onnx_runtime_says_where_it_looked() {
    let out = Command::new(env!("CARGO_BIN_EXE_gat_eval"))
        .arg("--model")
        .arg(shipped_dir())
        .arg("--data")
        .arg(golden_dir())
        .env_remove("AFFGRASP_VENV")
        .env_remove("ORT_DYLIB_PATH")
        .output()
        .expect("run gat_eval");
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("ONNX Runtime library not found") && stderr.contains("AFFGRASP_VENV"),
        "{stderr}"
    );
}
