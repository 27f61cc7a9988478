//! Grasp proposal time for one object on a 640x480 sim frame: `cargo bench -p grasp_proposer`.
//! Prints one table row per case (times in ms over repeated runs).

use std::time::Instant;

use affgrasp_core::robot::RobotModel;
use grasp_proposer::antipodal::{propose_grasps, GraspInput, GraspParams, GripperGeometry};

fn main() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../urdf/affgrasp_arm.urdf");
    let gripper = match RobotModel::from_file(path).map(|r| GripperGeometry::from_robot(&r)) {
        Ok(Ok(g)) => g,
        other => panic!("gripper: {other:?}"),
    };
    let n = 30;
    println!(
        "machine: {} logical CPUs; frame 640x480",
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(0)
    );
    println!(
        "{:<40} {:>5} {:>8} {:>9} {:>9} {:>9} {:>9}",
        "case", "runs", "grasps", "mean ms", "p50 ms", "min ms", "max ms"
    );
    for (scene, inst, samples, with_scene) in [
        ("knife_cake", "knife_1", 160, true),
        ("knife_cake", "knife_1", 160, false),
        ("knife_cake", "knife_1", 400, true),
        ("hammer_nail", "hammer_1", 160, true),
    ] {
        let fx = affgrasp_fixtures::Fixture::load(scene);
        let part = fx.part_mask(inst, "grasp");
        let objects = fx.mask_of(&fx.label_ids(|l| l["kind"] == "object"));
        let input = GraspInput {
            depth: &fx.depth,
            camera: &fx.camera,
            camera_in_base: &fx.camera_in_base,
            part_mask: &part,
            scene_mask: with_scene.then_some(&objects[..]),
            own_mask: None,
        };
        let params = GraspParams {
            samples,
            ..Default::default()
        };
        let mut count = 0;
        let mut t: Vec<f64> = (0..=n)
            .map(|_| {
                let s = Instant::now();
                let set = propose_grasps(&input, &gripper, &params).unwrap();
                count = set.grasps.len();
                s.elapsed().as_secs_f64() * 1e3
            })
            .skip(1)
            .collect();
        t.sort_by(f64::total_cmp);
        let mean = t.iter().sum::<f64>() / t.len() as f64;
        let name = format!(
            "{inst} handle, {samples} samples, scene {}",
            if with_scene { "mask" } else { "cloud" }
        );
        println!(
            "{name:<40} {n:>5} {count:>8} {mean:>9.2} {:>9.2} {:>9.2} {:>9.2}",
            t[t.len() / 2],
            t[0],
            t[t.len() - 1]
        );
    }
}
