//! Our forward kinematics of the URDF against MuJoCo's, which loads the same file in the sim
//! bridge: every link pose within 1 mm and 0.1 degree over 100 random joint configurations
//! inside the joint limits.

use std::collections::HashMap;
use std::path::Path;
use std::process::Command;

use affgrasp_core::robot::RobotModel;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

#[test]
fn rust_forward_kinematics_equals_mujoco_body_poses() {
    let python = std::env::var("AFFGRASP_PYTHON").unwrap_or_else(|_| {
        panic!("AFFGRASP_PYTHON is not set: run the tests through scripts/test.sh")
    });
    let urdf = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../urdf/affgrasp_arm.urdf");
    let out = std::env::temp_dir().join(format!("affgrasp_fk_{}.json", std::process::id()));
    let status = Command::new(&python)
        .args([
            "-m",
            "sim_bridge.fk_dump",
            "--n",
            "100",
            "--seed",
            "3",
            "--urdf",
        ])
        .arg(&urdf)
        .arg("--out")
        .arg(&out)
        .env("MUJOCO_GL", "osmesa")
        .status()
        .expect("running the MuJoCo FK dump");
    assert!(status.success(), "sim_bridge.fk_dump failed");
    let dump: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let _ = std::fs::remove_file(&out);

    let model = RobotModel::from_file(&urdf).unwrap();
    let samples = dump["samples"].as_array().unwrap();
    assert_eq!(samples.len(), 100);
    let (mut worst_mm, mut worst_deg, mut compared) = (0.0f64, 0.0f64, 0usize);
    for s in samples {
        let q: HashMap<String, f64> = s["q"]
            .as_object()
            .unwrap()
            .iter()
            .map(|(k, v)| (k.clone(), v.as_f64().unwrap()))
            .collect();
        let ours = model.link_poses(&q);
        for (link, pose) in s["bodies"].as_object().unwrap() {
            let xyz: Vec<f64> = pose["xyz"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            let w: Vec<f64> = pose["quat_wxyz"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            let theirs_q = UnitQuaternion::from_quaternion(Quaternion::new(w[0], w[1], w[2], w[3]));
            let mine = ours.get(link).unwrap_or_else(|| {
                panic!("MuJoCo has body `{link}`, the URDF model has no such link")
            });
            let d_mm =
                (mine.translation.vector - Vector3::new(xyz[0], xyz[1], xyz[2])).norm() * 1000.0;
            let d_deg = mine.rotation.angle_to(&theirs_q).to_degrees();
            worst_mm = worst_mm.max(d_mm);
            worst_deg = worst_deg.max(d_deg);
            assert!(
                d_mm < 1.0 && d_deg < 0.1,
                "link {link} at q={q:?}: {d_mm:.4} mm, {d_deg:.4} deg apart"
            );
            compared += 1;
        }
    }
    // Every URDF link was compared in every sample.
    assert_eq!(compared, 100 * model.links.len());
    println!("worst difference over {compared} link poses: {worst_mm:.6} mm, {worst_deg:.6} deg");
}
