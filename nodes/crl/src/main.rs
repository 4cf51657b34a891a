//! `crl`: the project's command. `main` only parses the command line and sets up
//! logging; each subcommand is a function in its own module returning `Result`.

mod bag_cmd;
mod bench_cmd;
mod env_cmd;
mod experiment_cmd;
mod graph_cmd;
mod launch_config;
mod plot_cmd;
mod progress;
mod security_cmd;
mod sequence_cmd;
mod slurm_cmd;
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
    /// Run the R&D node graph (sim, learner, distiller, policy, coordinator) inside this
    /// process over DDS; with no argument, launch_configs/quickstart.yaml.
    Run(graph_cmd::GraphArgs),
    /// Launch the node graph as supervised processes (Ctrl-C stops it cleanly).
    Launch(graph_cmd::GraphArgs),
    /// Run one node of the graph (sim_node, arm_node, learner_node, distiller_node, policy_node,
    /// coordinator_node, recorder_node, foxglove_node, or their short names: sim, learner, ...) with
    /// its ROS arguments.
    Node {
        /// Node name.
        name: String,
        /// `--ros-args ...`
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        ros_args: Vec<String>,
    },
    /// Run a task sequence in-process (R&D or a baseline) from a launch config:
    /// success matrix, NT, forgetting, plots; resumes a stopped run.
    Sequence(sequence_cmd::SequenceArgs),
    /// The two-task study (the paper's Figure 2) as the official code runs it: every
    /// task from scratch, then each ordered group pair's second task fine-tuned from
    /// its first task's networks; writes a spec and runs it as `crl experiment`.
    Study(experiment_cmd::StudyArgs),
    /// Run an experiment spec (launch_configs/experiments/*.yaml): its runs in
    /// parallel (--jobs), skipping finished ones and resuming stopped ones;
    /// --status shows what is done and left; results aggregated over seeds.
    Experiment(experiment_cmd::ExperimentArgs),
    /// Plot a metric of one or more runs (metrics.jsonl) against env steps, as PNG.
    Plot(plot_cmd::PlotArgs),
    /// MCAP recordings: info, repair, play (over DDS, or --dry-run), bench, record-demo.
    Bag(bag_cmd::BagArgs),
    /// Benchmarks with ratios measured in the same run (graph vs in-process training, recorder overhead).
    Bench {
        #[command(subcommand)]
        command: bench_cmd::BenchCommand,
    },
    /// DDS Security keystores and enclaves (SROS2's layout; nodes are secured
    /// with ROS_SECURITY_ENABLE=true and ROS_SECURITY_KEYSTORE).
    Security {
        #[command(subcommand)]
        command: security_cmd::SecurityCommand,
    },
    /// Validate launch configs (launch_configs/*.yaml) and print the resolved run.
    CheckConfig {
        /// Files to check.
        #[arg(required = true)]
        files: Vec<std::path::PathBuf>,
    },
}

fn main() -> std::process::ExitCode {
    transport::runtime::init_logging_with(progress::LogWriter);
    let cli = Cli::parse();
    transport::runtime::exit_code(run(cli))
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Env { command } => env_cmd::run(command),
        Command::Train(args) => train_cmd::run(args),
        Command::Plot(args) => plot_cmd::run(args),
        Command::Bag(args) => bag_cmd::run(args),
        Command::Bench { command } => bench_cmd::run(command),
        Command::Security { command } => security_cmd::run(command),
        Command::Sequence(args) => sequence_cmd::run(args),
        Command::Run(args) => graph_cmd::run_in_process(args),
        Command::Launch(args) => graph_cmd::launch(args),
        Command::Node { name, ros_args } => graph_cmd::run_one(&name, ros_args),
        Command::Study(args) => experiment_cmd::run_study(args),
        Command::Experiment(args) => experiment_cmd::run(args),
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
