fn main() -> std::process::ExitCode {
    affgrasp_cell::cell_node::run_main(
        primitive_executor::node::NODE_NAME,
        primitive_executor::node::run,
    )
}
