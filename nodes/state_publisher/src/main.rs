//! state_publisher: `state_publisher --ros-args -p urdf_path:=urdf/affgrasp_arm.urdf`

fn main() -> std::process::ExitCode {
    affgrasp_cell::cell_node::run_main(state_publisher::node::NODE_NAME, state_publisher::run)
}
