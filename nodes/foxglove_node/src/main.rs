//! `foxglove_node`: logging, the ROS arguments and signals ([`transport::runtime::node_main`]), then serves the live view until Ctrl-C / SIGTERM.

fn main() -> std::process::ExitCode {
    transport::runtime::node_main("foxglove_node", foxglove_node::run, foxglove_node::summary)
}
