//! grasp_proposer: turns the graspable (or, for a handover, functional) mask and the depth image
//! into 6-DoF grasps. This version joins the graph with its endpoints and answers its service
//! with a refusal; grasp proposal comes with the task-to-grasp issue.

fn main() -> std::process::ExitCode {
    affgrasp_cell::cell_node::run_main("grasp_proposer", grasp_proposer::run)
}
