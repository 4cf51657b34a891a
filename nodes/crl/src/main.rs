//! `crl`: the project's command. `main` only parses the command line and sets up
//! logging; each subcommand is a function in its own module returning `Result`.

mod env_cmd;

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
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Env { command } => env_cmd::run(command),
    }
}
