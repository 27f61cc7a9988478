//! grasp_proposer: 6-DoF grasps from the depth image inside an object's part mask.

fn main() -> std::process::ExitCode {
    affgrasp_cell::cell_node::run_main(grasp_proposer::node::NODE_NAME, grasp_proposer::run)
}
