//! What the executor's integration tests share: the cell's URDF, the sim's home pose, a planner
//! with the default parameters, and top-down grasp poses.
#![allow(dead_code)]

use affgrasp_core::robot::RobotModel;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use primitive_executor::config::Config;
use primitive_executor::stages::Planner;

pub const URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../urdf/affgrasp_arm.urdf");

/// The sim's home pose: tcp above the table, pointing down.
pub const HOME: [f64; 6] = [0.0, 0.2, 1.6, 0.0, 1.34, 0.0];

/// A planner for the cell's URDF with every other parameter at its default.
pub fn planner() -> Planner {
    planner_with(&[])
}

/// A planner for the cell's URDF with the node parameters `params` (name, value as on the
/// command line) and every other at its default.
pub fn planner_with(params: &[(&str, &str)]) -> Planner {
    let mut params: Vec<(String, String)> = (params.iter())
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    params.push(("urdf_path".into(), URDF.into()));
    let args = affgrasp_cell::ros_args::RosArgs {
        params,
        ..Default::default()
    };
    let cfg: Config = affgrasp_cell::params::load_config(&args, "/primitive_executor")
        .unwrap()
        .0;
    Planner::new(RobotModel::from_file(URDF).unwrap(), cfg).unwrap()
}

/// A tcp pose whose z (approach) points down: pi about x, then `yaw` about the vertical.
pub fn top_grasp(x: f64, y: f64, z: f64, yaw: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
    )
}

pub mod fixture;
