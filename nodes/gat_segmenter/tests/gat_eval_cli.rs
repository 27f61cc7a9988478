//! gat_eval on the shipped model's golden crops: report, grid, and a clear error without ONNX Runtime.

use std::path::PathBuf;
use std::process::Command;

fn shipped_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("models")
        .join("gat_mobilenetv2_sim_v5")
}

#[test]
fn gat_eval_writes_a_report_and_a_grid() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let (json, grid) = (tmp.path().join("eval.json"), tmp.path().join("grid.png"));
    for extra in [&[][..], &["--no-depth"][..]] {
        let out = Command::new(env!("CARGO_BIN_EXE_gat_eval"))
            .arg("--model")
            .arg(shipped_dir())
            .arg("--data")
            .arg(shipped_dir().join("golden"))
            .arg("--json")
            .arg(&json)
            .arg("--grid")
            .arg(&grid)
            .args(["--threads", "1"])
            .args(extra)
            .output()
            .expect("run gat_eval");
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "gat_eval failed: {stdout}\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(stdout.contains("mean"), "{stdout}");
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).expect("report")).expect("json");
        assert_eq!(report["count"], 2);
        assert_eq!(report["depth_injector"], extra.is_empty());
        assert_eq!(report["per_class"].as_array().map(|a| a.len()), Some(8));
        let miou = report["miou"].as_f64().expect("miou");
        assert!((0.0..=1.0).contains(&miou));
        let png = std::fs::read(&grid).expect("grid");
        assert_eq!(&png[1..4], b"PNG");
    }
}

#[test]
fn gat_eval_without_onnx_runtime_says_where_it_looked() {
    let out = Command::new(env!("CARGO_BIN_EXE_gat_eval"))
        .arg("--model")
        .arg(shipped_dir())
        .arg("--data")
        .arg(shipped_dir().join("golden"))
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
