//! `recorder_node`: logging, the ROS arguments and signals ([`transport::runtime::node_main`]), then records until Ctrl-C / SIGTERM.

fn main() -> std::process::ExitCode {
    transport::runtime::node_main("recorder_node", recorder_node::run, |s| {
        format!("{} messages, {} chunks in {}", s.recording.messages, s.recording.chunks, s.mcap_path.display())
    })
}
