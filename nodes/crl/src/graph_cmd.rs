//! `crl run` and `crl launch`: the R&D node graph from a launch config.
//!
//! Both resolve the launch config (validated before anything starts), write
//! `<out>/config.json` (the one config every node reads), and start:
//! sim_node (the driver), learner_node, distiller_node (R&D only),
//! policy_node, coordinator_node and, with `--record FILE`, recorder_node.
//! `crl run` runs them as threads of this process (each its own DDS
//! participant); `crl launch` as supervised child processes (Ctrl-C stops
//! them all cleanly; a node that dies is reported with its exit status and
//! the graph is stopped). Exactly one node drives the simulator at a time:
//! the learner while it trains, the policy node while the coordinator
//! evaluates, each engaged explicitly through `sim/engage`.
//!
//! Faults: the learner, the distiller and the coordinator keep their state
//! after every task in `<out>/state/` (parameter `state_dir`). `crl launch`
//! restarts a node that fails (exits with an error or a signal) up to
//! `--max-restarts` times with a backoff of 1 s, 2 s, 4 s, ... (at most
//! 30 s), and reports each start, exit, restart and give-up on
//! `/crl/launch/events` (crl_msgs/NodeEvent) and in its log; a restarted
//! node resumes from its state, the coordinator redoes the step that the
//! fault interrupted (from the state before the task), and the sequence
//! goes on. A restarted recorder writes a new file (`<name>.restart<k>.mcap`).
//! `--resume` continues a graph that was stopped or killed as a whole, from
//! `<out>/state/`; without it a run starts fresh (its old state removed).
//! At most the task in progress is redone.

use std::path::PathBuf;
use std::process::{Child, Command};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::Args;
use transport::runtime::Shutdown;
use transport::RosArgs;

use crate::launch_config::{self, node_name};

#[derive(Debug, Args)]
pub struct GraphArgs {
    /// Launch config (default: launch_configs/quickstart.yaml).
    config: Option<PathBuf>,
    /// Results directory (default: the config's `out`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Override the env-step budget per task.
    #[arg(long)]
    steps_per_task: Option<u64>,
    /// DDS domain (default: $ROS_DOMAIN_ID, else 0).
    #[arg(long)]
    domain: Option<u16>,
    /// Also record every graph topic into this MCAP file.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Serve every graph topic to Foxglove on this WebSocket port (the live
    /// view, foxglove_node; open `ws://HOST:PORT` in Foxglove).
    #[arg(long, value_name = "PORT")]
    live_view: Option<u16>,
    /// Continue the run in the results directory from its kept state (after
    /// the whole graph was stopped or killed): its config must be this one.
    #[arg(long)]
    resume: bool,
    /// `crl launch`: restarts of a failed node before the graph is stopped.
    #[arg(long, default_value_t = 3)]
    max_restarts: u32,
}

/// One node of the graph: its executable, parameters and the rest of its
/// ROS arguments (name, namespace, remappings a launch file declared).
#[derive(Debug, Clone)]
pub struct NodeSpec {
    pub name: &'static str,
    pub params: Vec<(String, String)>,
    pub extra: Vec<String>,
    /// The host `crl launch` starts it on (None: this machine).
    pub host: Option<launch_config::Host>,
}

/// The launcher's ROS 2 environment, passed explicitly to nodes on other hosts.
const ROS_ENV: [&str; 9] = [
    "ROS_DOMAIN_ID",
    "ROS_AUTOMATIC_DISCOVERY_RANGE",
    "ROS_LOCALHOST_ONLY",
    "ROS_DISTRO",
    "RUST_LOG",
    transport::security::ENABLE_ENV,
    transport::security::KEYSTORE_ENV,
    transport::security::STRATEGY_ENV,
    transport::security::ENCLAVE_OVERRIDE_ENV,
];

impl NodeSpec {
    fn new(name: &'static str, params: Vec<(String, String)>) -> Self {
        Self { name, params, extra: Vec::new(), host: None }
    }

    /// The command that starts this node as a process: `exe node NAME
    /// --ros-args ...` here, or behind its host's `exec_prefix` there.
    fn command(&self, exe: &std::path::Path, domain: Option<u16>) -> Command {
        let Some(h) = &self.host else {
            let mut cmd = Command::new(exe);
            cmd.arg("node").arg(self.name).args(self.ros_args());
            if let Some(d) = domain {
                cmd.env("ROS_DOMAIN_ID", d.to_string());
            }
            return cmd;
        };
        let mut cmd = Command::new(&h.exec_prefix[0]);
        cmd.args(&h.exec_prefix[1..]).arg("env");
        for k in ROS_ENV {
            let v = if k == "ROS_DOMAIN_ID" { domain.map(|d| d.to_string()) } else { None };
            if let Some(v) = v.or_else(|| std::env::var(k).ok()) {
                cmd.arg(format!("{k}={v}"));
            }
        }
        cmd.arg(h.crl.clone().unwrap_or_else(|| exe.display().to_string()));
        cmd.arg("node").arg(self.name).args(self.ros_args());
        cmd
    }

    fn ros_args(&self) -> Vec<String> {
        let mut v = vec!["--ros-args".to_string()];
        for (k, val) in &self.params {
            v.push("-p".into());
            v.push(format!("{k}:={val}"));
        }
        v.extend(self.extra.iter().cloned());
        v
    }
}

/// The folder under the results directory where the nodes keep their state.
pub const STATE_DIR: &str = "state";

/// Resolves the config, writes `<out>/config.json`, returns the node list.
pub fn plan(a: &GraphArgs) -> Result<(continual::SequenceConfig, PathBuf, Vec<NodeSpec>)> {
    let path = a.config.clone().unwrap_or_else(|| PathBuf::from("launch_configs/quickstart.yaml"));
    let lc = launch_config::load(&path)?;
    let mut cfg = lc.sequence.clone();
    if let Some(s) = a.steps_per_task {
        anyhow::ensure!(s > 0, "--steps-per-task: must be positive");
        cfg.steps_per_task = s;
    }
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from(&lc.out));
    let state = out.join(STATE_DIR);
    if a.resume {
        // The kept state belongs to the config stored beside it, and only to that.
        let stored = continual::runner::check_stored_config(&cfg, &out).context("--resume")?;
        anyhow::ensure!(stored && state.exists(), "--resume: {} holds no run to continue", out.display());
    } else if state.exists() {
        std::fs::remove_dir_all(&state).with_context(|| format!("removing the old state {}", state.display()))?;
    }
    let mut nodes = plan_config(&cfg, &out, a.record.as_deref(), lc.nodes.as_deref(), lc.drivers)
        .with_context(|| path.display().to_string())?;
    if let Some(port) = a.live_view {
        add_live_view(&mut nodes, port, lc.drivers);
    }
    Ok((cfg, out, nodes))
}

/// `--live-view PORT`: a foxglove_node on `port` joins before the
/// coordinator (a declared one is told the port instead).
fn add_live_view(nodes: &mut Vec<NodeSpec>, port: u16, drivers: usize) {
    let port = ("port".to_string(), port.to_string());
    if let Some(n) = nodes.iter_mut().find(|n| n.name == "foxglove_node") {
        n.params.retain(|(k, _)| k != "port");
        n.params.push(port);
        return;
    }
    let mut params = vec![port];
    if drivers > 1 {
        params.push((transport::names::DRIVERS_PARAM.to_string(), drivers.to_string()));
    }
    let at = nodes.iter().position(|n| n.name == "coordinator_node").unwrap_or(nodes.len());
    nodes.insert(at, NodeSpec::new("foxglove_node", params));
}

/// The node list for a resolved config; writes `<out>/config.json`.
///
/// `declared`: the launch file's `nodes` section. Absent, the default graph:
/// sim, learner, distiller (R&D only), policy, recorder (with `record`),
/// coordinator. Each node gets the launcher's parameters (the config, the
/// results directory, the policy node's weights topic, the sim's first task
/// and seed), then what the declaration sets over them.
pub fn plan_config(
    cfg: &continual::SequenceConfig,
    out: &std::path::Path,
    record: Option<&std::path::Path>,
    declared: Option<&[launch_config::DeclaredNode]>,
    drivers: usize,
) -> Result<Vec<NodeSpec>> {
    if cfg.shared_head {
        bail!("shared_head: the policy node serves one head per task; run shared-head configs with `crl sequence`");
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let cfg_path = out.join("config.json");
    // Through a JSON value, as `crl sequence` writes it, so `--resume` compares like with like.
    std::fs::write(&cfg_path, serde_json::to_string_pretty(&serde_json::to_value(cfg)?)?)?;
    let c = cfg_path.display().to_string();
    let p = |k: &str, v: &str| (k.to_string(), v.to_string());
    let weights_topic = transport::names::deployable_weights(cfg.method == continual::Method::Rnd);
    let n = drivers.to_string();
    let with_drivers = |mut v: Vec<(String, String)>| {
        if drivers > 1 {
            v.push(p(transport::names::DRIVERS_PARAM, &n));
        }
        v
    };
    let state = |node: &str| p("state_dir", &out.join(STATE_DIR).join(node).display().to_string());
    let launcher_params = |exec: &str| -> Vec<(String, String)> {
        match exec {
            "sim_node" => vec![p("task", &cfg.tasks[0]), p("seed", &cfg.seed.to_string())],
            "arm_node" => vec![p("task", &cfg.tasks[0])],
            "learner_node" => with_drivers(vec![p("config", &c), state("learner")]),
            "distiller_node" => vec![p("config", &c), state("distiller")],
            "policy_node" => vec![p("weights_topic", weights_topic)],
            "recorder_node" => {
                with_drivers(record.map(|r| vec![p("output", &r.display().to_string())]).unwrap_or_default())
            }
            "coordinator_node" => {
                with_drivers(vec![p("config", &c), p("out", &out.display().to_string()), state("coordinator")])
            }
            _ => Vec::new(),
        }
    };
    // Drivers 1.. of the default graph: sim nodes in their own namespace, with
    // the absolute /clock and /joint_states moved there (the graph's clock and
    // joint states stay driver 0's).
    let extra_driver = |j: usize| NodeSpec {
        extra: std::iter::once(format!(
            "__ns:={}/{}",
            transport::names::NAMESPACE,
            transport::names::driver_namespace(j)
        ))
        .chain(transport::names::DRIVER_REMAPS.iter().map(|(from, to)| format!("{from}:={to}")))
        .flat_map(|r| ["-r".to_string(), r])
        .collect(),
        ..NodeSpec::new("sim_node", launcher_params("sim_node"))
    };
    let mut default_graph = vec!["sim_node", "learner_node"];
    if cfg.method == continual::Method::Rnd {
        default_graph.push("distiller_node");
    }
    default_graph.push("policy_node");
    let Some(declared) = declared else {
        if record.is_some() {
            default_graph.push("recorder_node");
        }
        default_graph.push("coordinator_node");
        let mut nodes: Vec<NodeSpec> =
            default_graph.into_iter().map(|n| NodeSpec::new(n, launcher_params(n))).collect();
        nodes.splice(1..1, (1..drivers).map(extra_driver));
        return Ok(nodes);
    };
    let mut nodes: Vec<NodeSpec> = declared
        .iter()
        .map(|d| {
            let mut params = launcher_params(d.exec);
            params.retain(|(k, _)| !d.params.iter().any(|(dk, _)| dk == k));
            params.extend(d.params.iter().cloned());
            NodeSpec { name: d.exec, params, extra: d.remap_args(), host: d.host.clone() }
        })
        .collect();
    if record.is_some() && !nodes.iter().any(|n| n.name == "recorder_node") {
        let at = nodes.iter().position(|n| n.name == "coordinator_node").unwrap_or(nodes.len());
        nodes.insert(at, NodeSpec::new("recorder_node", launcher_params("recorder_node")));
    }
    for n in default_graph.iter().filter(|n| !nodes.iter().any(|d| d.name == **n)) {
        tracing::info!(node = n, "not declared in the launch file: expected to run elsewhere on the DDS domain");
    }
    Ok(nodes)
}

fn run_node(name: &str, args: &RosArgs, shutdown: &Shutdown) -> Result<String> {
    Ok(match name {
        "sim_node" => format!("{:?}", sim_node::run(args, shutdown)?),
        "arm_node" => format!("{:?}", arm_node::run(args, shutdown)?),
        "learner_node" => format!("{:?}", learner_node::run(args, shutdown)?),
        "distiller_node" => format!("{:?}", distiller_node::run(args, shutdown)?),
        "policy_node" => format!("{:?}", policy_node::run(args, shutdown)?),
        "recorder_node" => {
            let st = recorder_node::run(args, shutdown)?;
            format!(
                "{}: {} messages on {} topics, {} chunks, {} malformed, {} lost",
                st.mcap_path.display(),
                st.recording.messages,
                st.recording.topics.values().filter(|t| t.message_count > 0).count(),
                st.recording.chunks,
                st.malformed,
                st.lost
            )
        }
        "foxglove_node" => foxglove_node::summary(&foxglove_node::run(args, shutdown)?),
        "coordinator_node" => serde_json::to_string_pretty(&coordinator_node::run(args, shutdown)?.summary)?,
        other => {
            bail!("{}", node_name(other).err().map_or_else(|| format!("node {other} has no runner"), |e| e.to_string()))
        }
    })
}

/// `crl run`: the whole graph in this process.
pub fn run_in_process(a: GraphArgs) -> Result<()> {
    let (cfg, out, nodes) = plan(&a)?;
    if let Some(n) = nodes.iter().find(|n| n.host.is_some()) {
        bail!(
            "{} is placed on host {}: `crl run` runs every node in this process; start a graph with hosts with `crl launch`",
            n.name,
            n.host.as_ref().map_or("", |h| h.name.as_str())
        );
    }
    if let Some(d) = a.domain {
        std::env::set_var("ROS_DOMAIN_ID", d.to_string());
    }
    let shutdown = Shutdown::on_signals()?;
    tracing::info!(name = %cfg.name, tasks = ?cfg.tasks, method = cfg.method.name(), out = %out.display(), "graph starting (in-process)");
    let t0 = Instant::now();
    let summary = run_nodes(&nodes, &shutdown)?;
    print!("{summary}");
    println!();
    println!("results: {} ({:.0} s)", out.display(), t0.elapsed().as_secs_f64());
    Ok(())
}

/// How long the node threads get to stop once the coordinator is done.
const STOP_GRACE: Duration = Duration::from_secs(30);

/// Runs `nodes` as threads of this process until the coordinator finishes;
/// returns the coordinator's summary (pretty JSON). The other nodes are told
/// to stop then and get [`STOP_GRACE`]; one that has not stopped by then is
/// named in an error log and left behind (a `crl run` process exits anyway),
/// so a node stuck in its teardown cannot hang the command.
pub fn run_nodes(nodes: &[NodeSpec], shutdown: &Shutdown) -> Result<String> {
    // Every argument is checked before any node starts: a node started before
    // a bad argument was found would wait for a shutdown nobody triggers.
    let coord = nodes.iter().find(|n| n.name == "coordinator_node").context("no coordinator")?;
    let coord_args = RosArgs::parse(coord.ros_args())?;
    let others = nodes
        .iter()
        .filter(|n| n.name != "coordinator_node")
        .map(|spec| Ok((spec.name, RosArgs::parse(spec.ros_args())?)))
        .collect::<Result<Vec<_>>>()?;
    let mut handles = Vec::new();
    for (name, args) in others {
        let sd = shutdown.clone();
        let spawned = std::thread::Builder::new().name(name.into()).spawn(move || run_node(name, &args, &sd));
        match spawned {
            Ok(h) => handles.push((name, h)),
            Err(e) => {
                shutdown.trigger();
                join_within(handles, STOP_GRACE);
                return Err(e).with_context(|| format!("starting the {name} thread"));
            }
        }
    }
    let r = run_node(coord.name, &coord_args, shutdown);
    shutdown.trigger();
    join_within(handles, STOP_GRACE);
    r
}

/// Joins node threads, logging how each ended, until `grace` has passed;
/// returns the names of those still running then (their threads are left
/// detached).
fn join_within(
    handles: Vec<(&'static str, std::thread::JoinHandle<Result<String>>)>,
    grace: Duration,
) -> Vec<&'static str> {
    let deadline = Instant::now() + grace;
    let mut stuck = Vec::new();
    for (name, h) in handles {
        while !h.is_finished() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(20));
        }
        if !h.is_finished() {
            stuck.push(name);
            continue;
        }
        match h.join() {
            Ok(Ok(stats)) => tracing::info!(node = name, %stats, "node stopped"),
            Ok(Err(e)) => tracing::warn!(node = name, error = %format!("{e:#}"), "node failed"),
            Err(_) => tracing::warn!(node = name, "node panicked"),
        }
    }
    if !stuck.is_empty() {
        tracing::error!(nodes = ?stuck, grace_secs = grace.as_secs_f64(), "nodes did not stop in time after the shutdown; leaving them behind");
    }
    stuck
}

/// `crl node NAME --ros-args ...`: one node of the graph in this process
/// (what `crl launch` starts as each child, so the children are always the
/// same build as the launcher; the standalone `*_node` binaries are equivalent).
pub fn run_one(name: &str, ros_args: Vec<String>) -> Result<()> {
    let name = node_name(name)?;
    let args = RosArgs::parse(ros_args)?;
    let shutdown = Shutdown::on_signals()?;
    let stats = run_node(name, &args, &shutdown)?;
    if name == "coordinator_node" {
        println!("{stats}");
        tracing::info!(node = name, "stopped");
    } else {
        tracing::info!(node = name, %stats, "stopped");
    }
    Ok(())
}

fn terminate(children: &mut [Supervised]) {
    for s in children.iter() {
        // SIGTERM: each node's signal handler stops it cleanly (the recorder finishes its file).
        sigterm(s.child.id());
    }
    let t0 = Instant::now();
    for Supervised { spec, child: c, .. } in children.iter_mut() {
        let name = &spec.name;
        loop {
            match c.try_wait() {
                Ok(Some(st)) => {
                    tracing::info!(node = *name, status = %st, "stopped");
                    break;
                }
                Ok(None) if t0.elapsed() < Duration::from_secs(10) => std::thread::sleep(Duration::from_millis(50)),
                _ => {
                    tracing::warn!(node = *name, "did not stop in 10 s; killing");
                    let _ = c.kill();
                    let _ = c.wait();
                    break;
                }
            }
        }
    }
}

fn sigterm(pid: u32) {
    let _ = Command::new("kill").arg("-TERM").arg(pid.to_string()).status();
}

/// The supervisor's reports on `/crl/launch/events`.
struct Events {
    // Fields drop in this order: the publisher before its node (RustDDS
    // logs an error for a writer removed after its participant).
    publisher: transport::Publisher<crl_msgs::crl_msgs::msg::NodeEvent>,
    clock: transport::Clock,
    _node: transport::Node,
}

impl Events {
    fn new(domain: Option<u16>) -> Result<Self> {
        let mut node = transport::Node::new("launch", &RosArgs::default(), domain)?;
        let publisher = node.publisher(transport::names::LAUNCH_EVENTS, transport::qos::latched())?;
        let clock = node.clock();
        Ok(Self { publisher, clock, _node: node })
    }

    fn send(&self, node: &str, event: &str, pid: u32, status: &str, restarts: u32, message: String) {
        let e = crl_msgs::crl_msgs::msg::NodeEvent {
            header: crl_msgs::std_msgs::msg::Header { stamp: self.clock.now(), frame_id: String::new() },
            node: node.into(),
            event: event.into(),
            pid: i32::try_from(pid).unwrap_or(-1),
            status: status.into(),
            restarts,
            message,
        };
        if let Err(e) = self.publisher.publish(e) {
            tracing::warn!(error = %e, "publishing a supervisor event");
        }
    }
}

/// One node process under supervision.
struct Supervised {
    spec: NodeSpec,
    child: Child,
    restarts: u32,
}

/// The spec of a node's `k`-th restart: the same, but a recorder writes a
/// new file (`x.mcap` -> `x.restart<k>.mcap`) and leaves what it wrote.
fn restart_spec(spec: &NodeSpec, k: u32) -> NodeSpec {
    let mut s = spec.clone();
    if s.name == "recorder_node" {
        for (key, v) in s.params.iter_mut().filter(|(key, _)| key == "output") {
            let path = PathBuf::from(&*v);
            let renamed = match (path.file_stem(), path.extension()) {
                (Some(stem), Some(ext)) => {
                    path.with_file_name(format!("{}.restart{k}.{}", stem.to_string_lossy(), ext.to_string_lossy()))
                }
                _ => PathBuf::from(format!("{v}.restart{k}")),
            };
            tracing::info!(node = %key, from = %v, to = %renamed.display(), "the restarted recorder writes a new file");
            *v = renamed.display().to_string();
        }
    }
    s
}

/// `crl launch`: the graph as supervised processes.
pub fn launch(a: GraphArgs) -> Result<()> {
    let (cfg, out, nodes) = plan(&a)?;
    let exe = std::env::current_exe()?;
    let shutdown = Shutdown::on_signals()?;
    let events = Events::new(a.domain)?;
    let mut sup: Vec<Supervised> = Vec::new();
    for spec in &nodes {
        let mut cmd = spec.command(&exe, a.domain);
        match cmd.spawn().with_context(|| format!("starting {} ({cmd:?})", spec.name)) {
            Ok(c) => {
                let host = spec.host.as_ref().map_or("local", |h| h.name.as_str());
                tracing::info!(node = spec.name, pid = c.id(), host, "started");
                events.send(spec.name, "started", c.id(), "", 0, format!("on {host}"));
                sup.push(Supervised { spec: spec.clone(), child: c, restarts: 0 });
            }
            Err(e) => {
                terminate(&mut sup);
                return Err(e);
            }
        }
    }
    tracing::info!(name = %cfg.name, out = %out.display(), resume = a.resume, "graph launched; Ctrl-C stops it");
    let outcome = supervise(&mut sup, &exe, &a, &events, &shutdown);
    terminate(&mut sup);
    outcome?;
    println!("results: {}", out.display());
    Ok(())
}

/// Waits for the coordinator to finish, restarting failed nodes.
fn supervise(
    sup: &mut [Supervised],
    exe: &std::path::Path,
    a: &GraphArgs,
    events: &Events,
    shutdown: &Shutdown,
) -> Result<()> {
    loop {
        if shutdown.is_set() {
            bail!("interrupted");
        }
        let ended = sup.iter_mut().enumerate().find_map(|(k, s)| s.child.try_wait().ok().flatten().map(|st| (k, st)));
        let Some((k, st)) = ended else {
            std::thread::sleep(Duration::from_millis(200));
            continue;
        };
        let s = &mut sup[k];
        let name = s.spec.name;
        if st.success() {
            if name == "coordinator_node" {
                return Ok(());
            }
            // A node that stopped cleanly was stopped on purpose (a lifecycle shutdown, a signal).
            events.send(name, "exited", s.child.id(), &st.to_string(), s.restarts, "stopped cleanly".into());
            bail!("node {name} exited with {st}");
        }
        events.send(name, "exited", s.child.id(), &st.to_string(), s.restarts, String::new());
        if s.restarts >= a.max_restarts {
            let why = format!("{} restart(s) allowed (--max-restarts)", a.max_restarts);
            events.send(name, "gave_up", s.child.id(), &st.to_string(), s.restarts, why.clone());
            bail!("node {name} exited with {st}; {why}, the graph stops");
        }
        let backoff = Duration::from_secs((1u64 << s.restarts.min(5)).min(30));
        tracing::warn!(node = name, status = %st, restarts = s.restarts, backoff_s = backoff.as_secs(), "node failed; restarting it from its state");
        let t = Instant::now();
        while t.elapsed() < backoff && !shutdown.is_set() {
            std::thread::sleep(Duration::from_millis(100));
        }
        s.restarts += 1;
        let spec = restart_spec(&s.spec, s.restarts);
        let mut cmd = spec.command(exe, a.domain);
        let c = cmd.spawn().with_context(|| format!("restarting {name} ({cmd:?})"))?;
        tracing::info!(node = name, pid = c.id(), restarts = s.restarts, "restarted");
        events.send(name, "restarted", c.id(), "", s.restarts, format!("after {st}"));
        s.child = c;
        s.spec = spec;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A node thread that does not stop is left behind after the grace
    /// period instead of hanging the caller; the others are joined.
    #[test]
    fn node_threads_that_do_not_stop_are_left_behind_after_the_grace_period() {
        let release = Shutdown::new();
        let r = release.clone();
        let stuck = std::thread::spawn(move || {
            while !r.is_set() {
                std::thread::sleep(Duration::from_millis(5));
            }
            Ok(String::new())
        });
        let done = std::thread::spawn(|| Ok("stats".to_string()));
        let failed = std::thread::spawn(|| Err(anyhow::anyhow!("boom")));
        let t0 = Instant::now();
        let left = join_within(
            vec![("sim_node", done), ("learner_node", stuck), ("policy_node", failed)],
            Duration::from_millis(300),
        );
        assert_eq!(left, ["learner_node"]);
        assert!(t0.elapsed() < Duration::from_secs(5), "{:?}", t0.elapsed());
        release.trigger();
    }

    #[test]
    fn nodes_by_full_or_short_name_and_unknown_ones_named() {
        assert_eq!(node_name("sim").unwrap(), "sim_node");
        assert_eq!(node_name("coordinator_node").unwrap(), "coordinator_node");
        let e = node_name("planner").unwrap_err().to_string();
        assert!(e.contains("\"planner\"") && e.contains("learner_node") && e.contains("recorder"), "{e}");
        for n in launch_config::NODES {
            assert_eq!(node_name(n).unwrap(), n);
        }
    }

    /// Declared nodes get the launcher's parameters (the config, the results
    /// directory, the sim's first task) under what they set themselves; with
    /// `--record` a recorder joins before the coordinator; no section: today's graph.
    #[test]
    fn declared_nodes_get_the_launchers_parameters() {
        use launch_config::tests::{with_nodes, GRAPH};
        use std::path::Path;
        let c = with_nodes("finetune", GRAPH).unwrap();
        let n = c.nodes.unwrap();
        let dir = tempfile::tempdir().unwrap();
        let specs = plan_config(&c.sequence, dir.path(), None, Some(&n), 1).unwrap();
        let sim = &specs[0];
        assert!(
            sim.params.contains(&("seed".into(), "7".into()))
                && sim.params.iter().filter(|(k, _)| k == "seed").count() == 1
        );
        assert!(sim.params.contains(&("task".into(), "reach".into())), "{:?}", sim.params);
        let coord = specs.iter().find(|s| s.name == "coordinator_node").unwrap();
        assert!(coord.params.iter().any(|(k, _)| k == "config") && coord.params.iter().any(|(k, _)| k == "out"));
        // With --record, a recorder joins before the coordinator.
        let specs = plan_config(&c.sequence, dir.path(), Some(Path::new("x.mcap")), Some(&n), 1).unwrap();
        assert_eq!(specs[specs.len() - 2].name, "recorder_node");
        // Without a section: today's graph.
        let d = plan_config(&c.sequence, dir.path(), None, None, 1).unwrap();
        // --live-view: a live view before the coordinator, with the drivers.
        let mut v = d.clone();
        add_live_view(&mut v, 9001, 2);
        assert_eq!(v[v.len() - 2].name, "foxglove_node");
        assert_eq!(
            v[v.len() - 2].params,
            [("port".to_string(), "9001".to_string()), ("drivers".to_string(), "2".to_string())]
        );
        add_live_view(&mut v, 9002, 2);
        assert_eq!(v.iter().filter(|n| n.name == "foxglove_node").count(), 1, "one live view, told the new port");
        assert!(v[v.len() - 2].params.contains(&("port".to_string(), "9002".to_string())));
        assert_eq!(
            d.iter().map(|s| s.name).collect::<Vec<_>>(),
            ["sim_node", "learner_node", "policy_node", "coordinator_node"]
        );
    }

    /// A node on another host starts behind the host's prefix, with the
    /// launcher's domain and that host's binary; a local one as before.
    #[test]
    fn a_node_on_a_host_starts_behind_its_prefix() {
        let mut spec = NodeSpec::new("sim_node", vec![("seed".into(), "7".into())]);
        let exe = std::path::Path::new("/here/crl");
        let argv = |c: &Command| {
            std::iter::once(c.get_program())
                .chain(c.get_args())
                .map(|a| a.to_string_lossy().to_string())
                .collect::<Vec<_>>()
        };
        let local = spec.command(exe, Some(5));
        assert_eq!(argv(&local), ["/here/crl", "node", "sim_node", "--ros-args", "-p", "seed:=7"]);
        assert!(local.get_envs().any(|(k, v)| k == "ROS_DOMAIN_ID" && v == Some("5".as_ref())));
        spec.host = Some(launch_config::Host {
            name: "arm".into(),
            exec_prefix: vec!["ssh".into(), "-T".into(), "robot@arm-pc".into()],
            crl: Some("/opt/crl".into()),
        });
        let a = argv(&spec.command(exe, Some(5)));
        assert_eq!(&a[..4], ["ssh", "-T", "robot@arm-pc", "env"]);
        assert!(a.contains(&"ROS_DOMAIN_ID=5".to_string()), "{a:?}");
        let at = a.iter().position(|x| x == "/opt/crl").expect("the host's binary");
        assert_eq!(&a[at..], ["/opt/crl", "node", "sim_node", "--ros-args", "-p", "seed:=7"]);
    }
}
