//! gat_segmenter: segments the graspable and functional parts of each detected object with the
//! GAT model and picks the object that best affords the task's verb. This version joins the graph
//! with its endpoints and logs what it receives; segmentation comes with the task-to-grasp issue.

fn main() -> std::process::ExitCode {
    affgrasp_cell::cell_node::run_main("gat_segmenter", gat_segmenter::run)
}
