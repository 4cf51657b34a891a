//! `distiller_node`: logging, the ROS arguments and signals ([`transport::runtime::node_main`]), then runs the node.

fn main() -> std::process::ExitCode {
    transport::runtime::node_main("distiller_node", distiller_node::run, |s| format!("{s:?}"))
}
