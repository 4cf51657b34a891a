//! `recorder_node`: sets up logging and the ROS arguments, then records until Ctrl-C / SIGTERM.

fn main() -> std::process::ExitCode {
    transport::runtime::exit_code(run())
}

fn run() -> anyhow::Result<()> {
    transport::runtime::init_logging();
    let args = transport::RosArgs::from_env()?;
    let shutdown = transport::runtime::Shutdown::on_signals()?;
    let stats = recorder_node::run(&args, &shutdown)?;
    tracing::info!(
        messages = stats.recording.messages,
        chunks = stats.recording.chunks,
        file = %stats.mcap_path.display(),
        "recorder_node stopped"
    );
    Ok(())
}
