//! `foxglove_node`: sets up logging and the ROS arguments, then serves the live view until Ctrl-C / SIGTERM.

fn main() -> std::process::ExitCode {
    transport::runtime::exit_code(run())
}

fn run() -> anyhow::Result<()> {
    transport::runtime::init_logging();
    let args = transport::RosArgs::from_env()?;
    let shutdown = transport::runtime::Shutdown::on_signals()?;
    let stats = foxglove_node::run(&args, &shutdown)?;
    tracing::info!("{}", foxglove_node::summary(&stats));
    Ok(())
}
