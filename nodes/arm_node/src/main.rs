//! `arm_node`: sets up logging and the ROS arguments, then runs the node.

fn main() -> std::process::ExitCode {
    transport::runtime::exit_code(run())
}

fn run() -> anyhow::Result<()> {
    transport::runtime::init_logging();
    let args = transport::RosArgs::from_env()?;
    let shutdown = transport::runtime::Shutdown::on_signals()?;
    let stats = arm_node::run(&args, &shutdown)?;
    tracing::info!(?stats, "arm_node stopped");
    Ok(())
}
