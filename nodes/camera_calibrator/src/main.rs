//! camera_calibrator: `camera_calibrator --ros-args -p urdf_path:=urdf/affgrasp_arm.urdf`

fn main() -> std::process::ExitCode {
    affgrasp_cell::cell_node::run_main(camera_calibrator::node::NODE_NAME, camera_calibrator::run)
}
