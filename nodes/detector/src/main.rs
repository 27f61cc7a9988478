//! detector: finds the objects on the table in the RGB-D frames and names the task's target.

fn main() -> std::process::ExitCode {
    affgrasp_cell::cell_node::run_main(detector::node::NODE_NAME, detector::run)
}
