//! `sim_node`: logging, the ROS arguments and signals ([`transport::runtime::node_main`]), then runs the node.

fn main() -> std::process::ExitCode {
    transport::runtime::node_main("sim_node", sim_node::run, |s| format!("{s:?}"))
}
