//! debug_overlay: `debug_overlay [--once PATH [--timeout S]] --ros-args -p urdf_path:=...`

fn main() -> std::process::ExitCode {
    affgrasp_cell::cell_node::run_main(debug_overlay::node::NODE_NAME, debug_overlay::run)
}
