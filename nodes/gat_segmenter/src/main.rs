//! gat_segmenter: segments the graspable and functional parts of each detected object with the
//! GAT model and picks the object that best affords the task's verb.

fn main() -> std::process::ExitCode {
    affgrasp_cell::cell_node::run_main(gat_segmenter::node::NODE_NAME, gat_segmenter::run)
}
