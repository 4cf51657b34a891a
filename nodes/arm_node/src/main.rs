//! `arm_node`: logging, the ROS arguments and signals ([`transport::runtime::node_main`]), then runs the node.

fn main() -> std::process::ExitCode {
    transport::runtime::node_main("arm_node", arm_node::run, |s| format!("{s:?}"))
}
