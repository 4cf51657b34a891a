//! `crl`: the project's command. `main` only parses the command line and sets up
//! logging; each subcommand is a function in its own module returning `Result`.

mod env_cmd;
mod launch_config;
mod plot_cmd;
mod train_cmd;

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(name = "crl", version, about = "Continual RL with Reset & Distill on Meta-World")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Environment tools: list tasks, roll out actions, run scripted policies, benchmark.
    Env {
        #[command(subcommand)]
        command: env_cmd::EnvCommand,
    },
    /// Train one task from scratch with SAC or PPO (metrics, checkpoint, policy weights).
    Train(train_cmd::TrainArgs),
    /// Plot a metric of one or more runs (metrics.jsonl) against env steps, as PNG.
    Plot(plot_cmd::PlotArgs),
    /// Validate launch configs (launch_configs/*.yaml) and print the resolved run.
    CheckConfig {
        /// Files to check.
        #[arg(required = true)]
        files: Vec<std::path::PathBuf>,
    },
}

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()))
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    match cli.command {
        Command::Env { command } => env_cmd::run(command),
        Command::Train(args) => train_cmd::run(args),
        Command::Plot(args) => plot_cmd::run(args),
        Command::CheckConfig { files } => {
            for f in files {
                let c = launch_config::load(&f)?;
                println!(
                    "{}: ok — {} on {} ({} tasks: {}), {} steps/task, seed {}, out {}",
                    f.display(),
                    c.method,
                    c.algo,
                    c.tasks.len(),
                    c.tasks.join(" "),
                    c.steps_per_task,
                    c.seed,
                    c.out
                );
            }
            Ok(())
        }
    }
}
