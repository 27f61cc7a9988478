//! detector: finds the task's target and the other objects in the RGB-D frames.
//! This version joins the graph with its endpoints and logs what it receives; detection comes
//! with the task-to-grasp issue.

fn main() -> std::process::ExitCode {
    affgrasp_cell::cell_node::run_main("detector", detector::run)
}
