//! `coordinator_node`: logging, the ROS arguments and signals ([`transport::runtime::node_main`]), then runs the node.

fn main() -> std::process::ExitCode {
    transport::runtime::node_main("coordinator_node", coordinator_node::run, |s| format!("{s:?}"))
}
