//! Launch configurations (`launch_configs/*.yaml`): which task sequence, method,
//! algorithm and budgets a run uses. Two stages, as in ripgrep's flags: the raw
//! YAML (`RawLaunchConfig`, unknown fields rejected) is validated and resolved
//! into a `LaunchConfig` before anything starts; every error names the field.

use anyhow::{bail, Context, Result};
use serde::Deserialize;
use std::path::Path;

/// Continual-learning methods (the paper's R&D and its baselines).
pub const METHODS: [&str; 6] = ["finetune", "ewc", "pandc", "clonex", "bc", "rnd"];
/// Online learners.
pub const ALGOS: [&str; 2] = ["sac", "ppo"];
/// Network options combinable with any method.
pub const NETWORK_OPTIONS: [&str; 2] = ["crelu", "infer"];

/// The YAML as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawLaunchConfig {
    /// Run name (results go to results/<name>/ unless `out` is given).
    pub name: String,
    /// A named task set (`easy`, `hard`, `random`, a group, `cw10`, ...) ...
    #[serde(default)]
    pub set: Option<String>,
    /// ... or an explicit list of tasks.
    #[serde(default)]
    pub tasks: Option<Vec<String>>,
    pub method: String,
    pub algo: String,
    #[serde(default)]
    pub network: Vec<String>,
    pub steps_per_task: u64,
    /// Env steps of each task when they differ (one per task; overrides steps_per_task).
    #[serde(default)]
    pub task_steps: Option<Vec<u64>>,
    #[serde(default)]
    pub seed: u64,
    #[serde(default = "default_eval_episodes")]
    pub eval_episodes: usize,
    #[serde(default)]
    pub out: Option<String>,
    /// Evaluate every this many env steps of a task (default: the paper's 1e5).
    #[serde(default)]
    pub eval_every_steps: Option<u64>,
    /// One actor head for all tasks (default: one per task, as in the paper).
    #[serde(default)]
    pub shared_head: bool,
    /// Environments of the task stepped together while training (default 1,
    /// the paper's one env; `continual::SequenceConfig::num_envs`). In the
    /// node graph one driver exchange then carries this many env steps.
    #[serde(default)]
    pub num_envs: Option<usize>,
    /// Driver nodes the learner collects from at once (default 1): the
    /// `num_envs` slots are split over them, and each steps its own at the
    /// same time (`crl run`/`crl launch` start that many sim nodes, driver
    /// `j` >= 1 in namespace `/crl/driver{j}`). Graph only; `crl sequence`
    /// ignores it (the same slots in one process).
    #[serde(default)]
    pub drivers: Option<usize>,
    /// Algorithm and method hyperparameters; fields not given keep the paper's defaults.
    #[serde(default)]
    pub sac: Option<rl::SacConfig>,
    #[serde(default)]
    pub ppo: Option<rl::PpoConfig>,
    #[serde(default)]
    pub distill: Option<continual::DistillConfig>,
    #[serde(default)]
    pub ewc: Option<continual::EwcConfig>,
    #[serde(default)]
    pub clonex: Option<continual::ClonexConfig>,
    #[serde(default)]
    pub pandc: Option<continual::PandcConfig>,
    /// The graph's nodes, in ROS 2 launch-YAML shape (`- node: {pkg, exec,
    /// name, namespace, param, remap}`); absent: the default graph
    /// ([`crate::graph_cmd::plan_config`]).
    #[serde(default)]
    pub nodes: Option<Vec<LaunchEntry>>,
    /// Hosts that `crl launch` starts nodes on (a node's `host`): name ->
    /// how to run a command there. Absent: every node on this machine.
    #[serde(default)]
    pub hosts: std::collections::BTreeMap<String, HostDecl>,
}

/// How `crl launch` starts a node on another host: `exec_prefix` goes before
/// the node's command line, e.g. `[ssh, -T, robot@arm-pc]` or (the tests'
/// hosts) `[ip, netns, exec, crl-h1]`. The node's command is
/// `env ROS_...=... <crl> node <exec> --ros-args ...`: the launcher's ROS 2
/// environment (domain id, discovery range) goes with it explicitly.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct HostDecl {
    pub exec_prefix: Vec<String>,
    /// The `crl` binary on that host (default: this binary's path, which
    /// the host must then have too: a shared file system, or the same install).
    #[serde(default)]
    pub crl: Option<String>,
}

/// A node's host, resolved: its name and how to start commands there.
#[derive(Debug, Clone, PartialEq)]
pub struct Host {
    pub name: String,
    pub exec_prefix: Vec<String>,
    pub crl: Option<String>,
}

/// One entry of the `nodes` section.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LaunchEntry {
    pub node: NodeDecl,
}

/// A node as a ROS 2 launch file declares it.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NodeDecl {
    /// The package: `crl` (its `crl node EXEC` runs every node).
    pub pkg: String,
    /// The executable: a node of the graph (`sim_node` or its short name `sim`).
    pub exec: String,
    /// Node name (`-r __node:=`); default: the node's own.
    #[serde(default)]
    pub name: Option<String>,
    /// Namespace (`-r __ns:=`); default `/crl`.
    #[serde(default)]
    pub namespace: Option<String>,
    /// Parameters (`-p name:=value`); `config` and `out` are the launcher's.
    #[serde(default)]
    pub param: Vec<ParamDecl>,
    /// Remappings (`-r from:=to`).
    #[serde(default)]
    pub remap: Vec<RemapDecl>,
    /// One of the config's `hosts` to start it on (`crl launch` only);
    /// default: this machine.
    #[serde(default)]
    pub host: Option<String>,
    /// Its DDS Security enclave (`--enclave`, used with
    /// ROS_SECURITY_ENABLE=true); default: the node's full name.
    #[serde(default)]
    pub enclave: Option<String>,
}

/// `- name: N\n  value: V` of a node's `param` list.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ParamDecl {
    pub name: String,
    pub value: serde_yaml_ng::Value,
}

/// `- from: A\n  to: B` of a node's `remap` list.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RemapDecl {
    pub from: String,
    pub to: String,
}

/// Parameters the launcher sets itself (the resolved config, the results directory).
pub const LAUNCHER_PARAMS: [&str; 2] = ["config", "out"];

/// A declared node, checked: its executable, and its ROS arguments less the
/// launcher's parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct DeclaredNode {
    pub exec: &'static str,
    pub name: Option<String>,
    pub namespace: Option<String>,
    /// `(name, value as YAML text)`.
    pub params: Vec<(String, String)>,
    pub remaps: Vec<(String, String)>,
    /// Where `crl launch` starts it (None: this machine).
    pub host: Option<Host>,
    /// `--enclave` (DDS Security).
    pub enclave: Option<String>,
}

impl DeclaredNode {
    /// The `-r` arguments: node name, namespace, remappings; and `--enclave`.
    pub fn remap_args(&self) -> Vec<String> {
        let mut v = Vec::new();
        if let Some(e) = &self.enclave {
            v.extend(["--enclave".to_string(), e.clone()]);
        }
        for (flag, val) in [("__node", &self.name), ("__ns", &self.namespace)] {
            if let Some(x) = val {
                v.extend(["-r".to_string(), format!("{flag}:={x}")]);
            }
        }
        for (from, to) in &self.remaps {
            v.extend(["-r".to_string(), format!("{from}:={to}")]);
        }
        v
    }
}

/// The graph's nodes (their executable names). `arm_node`, the real-arm
/// adapter, is a driver in `sim_node`'s place (declare one or the other).
pub const NODES: [&str; 8] = [
    "sim_node",
    "arm_node",
    "learner_node",
    "distiller_node",
    "policy_node",
    "recorder_node",
    "foxglove_node",
    "coordinator_node",
];

/// A node's executable name from its full or short name (`sim` = `sim_node`).
pub fn node_name(name: &str) -> Result<&'static str> {
    NODES.iter().copied().find(|n| *n == name || n.strip_suffix("_node") == Some(name)).ok_or_else(|| {
        anyhow::anyhow!(
            "unknown node {name:?}; the nodes are {} (or their short names: {})",
            NODES.join(", "),
            NODES.map(|n| n.trim_end_matches("_node")).join(", ")
        )
    })
}

/// The parameters node `exec` accepts.
fn node_params(exec: &str) -> &'static [&'static str] {
    match exec {
        "sim_node" => sim_node::PARAMS,
        "arm_node" => arm_node::PARAMS,
        "learner_node" => learner_node::PARAMS,
        "distiller_node" => distiller_node::PARAMS,
        "policy_node" => policy_node::PARAMS,
        "recorder_node" => recorder_node::PARAMS,
        "foxglove_node" => foxglove_node::PARAMS,
        "coordinator_node" => coordinator_node::PARAMS,
        _ => &[],
    }
}

/// Checks a `nodes` section: known executables and parameters, ROS names
/// that resolve, one node per fully qualified name, exactly one
/// coordinator, a distiller only for R&D. Nodes left out (a real arm for
/// `sim_node`, a learner on another host) are expected elsewhere on the domain.
fn validate_nodes(
    entries: &[LaunchEntry],
    method: &str,
    hosts: &std::collections::BTreeMap<String, HostDecl>,
) -> Result<Vec<DeclaredNode>> {
    for (name, h) in hosts {
        if h.exec_prefix.is_empty() || h.exec_prefix[0].trim().is_empty() {
            bail!("hosts.{name}.exec_prefix: give the command that runs a program there (e.g. [ssh, -T, user@host])");
        }
    }
    let mut out: Vec<DeclaredNode> = Vec::new();
    let mut names = std::collections::BTreeSet::new();
    for (i, LaunchEntry { node: d }) in entries.iter().enumerate() {
        let at = format!("nodes[{i}]");
        if d.pkg != "crl" {
            bail!("{at}.pkg: unknown package {:?}; the graph's nodes are in package crl", d.pkg);
        }
        let exec = node_name(&d.exec).map_err(|e| anyhow::anyhow!("{at}.exec: {e}"))?;
        let known = node_params(exec);
        let mut params = Vec::new();
        for (k, p) in d.param.iter().enumerate() {
            if LAUNCHER_PARAMS.contains(&p.name.as_str()) {
                bail!("{at}.param[{k}]: {} is set by the launcher (the resolved config and results directory)", p.name);
            }
            if !known.contains(&p.name.as_str()) {
                bail!("{at}.param[{k}]: {exec} has no parameter {:?}; it has {}", p.name, known.join(", "));
            }
            let text = serde_yaml_ng::to_string(&p.value)?.trim_end().to_string();
            params.push((p.name.clone(), text));
        }
        let host = match &d.host {
            None => None,
            Some(h) => {
                let decl = hosts.get(h).ok_or_else(|| {
                    let known: Vec<&str> = hosts.keys().map(String::as_str).collect();
                    anyhow::anyhow!(
                        "{at}.host: no host {h:?} in `hosts` (declared: {})",
                        if known.is_empty() { "none".to_string() } else { known.join(", ") }
                    )
                })?;
                Some(Host { name: h.clone(), exec_prefix: decl.exec_prefix.clone(), crl: decl.crl.clone() })
            }
        };
        let decl = DeclaredNode {
            exec,
            name: d.name.clone(),
            namespace: d.namespace.clone(),
            params,
            remaps: d.remap.iter().map(|r| (r.from.clone(), r.to.clone())).collect(),
            host,
            enclave: d.enclave.clone(),
        };
        let mut args = vec!["--ros-args".to_string()];
        args.extend(decl.remap_args());
        for (k, v) in &decl.params {
            args.extend(["-p".to_string(), format!("{k}:={v}")]);
        }
        let parsed = transport::RosArgs::parse(args).map_err(|e| anyhow::anyhow!("{at}: {e}"))?;
        let default_name = exec.trim_end_matches("_node");
        let resolver = transport::names::Resolver::new(
            parsed.namespace.as_deref().unwrap_or(transport::names::NAMESPACE),
            parsed.node_name.as_deref().unwrap_or(default_name),
            &parsed.remaps,
        )
        .map_err(|e| anyhow::anyhow!("{at}: {e}"))?;
        let fqn = resolver.fully_qualified_node_name();
        if !names.insert(fqn.clone()) {
            bail!("{at}: a second node named {fqn}");
        }
        if exec == "distiller_node" && method != "rnd" {
            bail!("{at}.exec: distiller_node serves R&D only (method is {method})");
        }
        out.push(decl);
    }
    let coordinators = out.iter().filter(|d| d.exec == "coordinator_node").count();
    if coordinators != 1 {
        bail!("nodes: exactly one coordinator_node is needed (the run ends when it finishes), found {coordinators}");
    }
    Ok(out)
}

fn default_eval_episodes() -> usize {
    50
}

/// A validated configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct LaunchConfig {
    pub name: String,
    pub tasks: Vec<String>,
    pub method: String,
    pub algo: String,
    pub network: Vec<String>,
    pub steps_per_task: u64,
    pub seed: u64,
    pub eval_episodes: usize,
    pub out: String,
    /// The continual runner's config resolved from this file.
    pub sequence: continual::SequenceConfig,
    /// The declared graph (`None`: the default graph).
    pub nodes: Option<Vec<DeclaredNode>>,
    /// Driver nodes the learner collects from (`drivers`, default 1).
    pub drivers: usize,
}

fn one_of(field: &str, value: &str, allowed: &[&str]) -> Result<()> {
    if allowed.contains(&value) {
        Ok(())
    } else {
        bail!("{field}: unknown value {value:?}; expected one of {}", allowed.join(", "))
    }
}

impl RawLaunchConfig {
    /// Checks every field and resolves the task sequence.
    pub fn validate(self) -> Result<LaunchConfig> {
        if self.name.trim().is_empty() || self.name.contains('/') {
            bail!("name: must be a non-empty file name, got {:?}", self.name);
        }
        let tasks: Vec<String> = match (&self.set, &self.tasks) {
            (Some(_), Some(_)) => bail!("set, tasks: give one of them, not both"),
            (None, None) => bail!("set, tasks: one of them is required"),
            (Some(set), None) => metaworld::sets::resolve(set, self.seed)
                .map_err(|e| anyhow::anyhow!("set: {e}"))?
                .into_iter()
                .map(String::from)
                .collect(),
            (None, Some(list)) => list.clone(),
        };
        if tasks.is_empty() {
            bail!("tasks: the sequence is empty");
        }
        for (i, t) in tasks.iter().enumerate() {
            metaworld::entry(t).map_err(|e| anyhow::anyhow!("tasks[{i}]: {e}"))?;
        }
        one_of("method", &self.method, &METHODS)?;
        one_of("algo", &self.algo, &ALGOS)?;
        if self.method == "bc" && self.algo != "ppo" {
            bail!("method: bc is ClonEx's PPO variant; use clonex with sac");
        }
        if self.method == "pandc" && self.algo != "sac" {
            bail!("method: pandc runs with sac (the paper reports P&C with SAC only)");
        }
        for (i, n) in self.network.iter().enumerate() {
            one_of(&format!("network[{i}]"), n, &NETWORK_OPTIONS)?;
        }
        if self.steps_per_task == 0 {
            bail!("steps_per_task: must be positive");
        }
        if self.eval_episodes == 0 {
            bail!("eval_episodes: must be positive");
        }
        let out = self.out.clone().unwrap_or_else(|| format!("results/{}", self.name));
        let method = continual::Method::parse(&self.method)?;
        let algo: continual::Algo = serde_json::from_value(serde_json::Value::String(self.algo.clone()))?;
        let network: Vec<continual::NetworkOption> = serde_json::from_value(serde_json::to_value(&self.network)?)?;
        let tnames: Vec<&str> = tasks.iter().map(String::as_str).collect();
        let mut sequence = continual::SequenceConfig::new(&self.name, &tnames, method, algo, self.steps_per_task);
        sequence.network = network;
        sequence.task_steps = self.task_steps.clone();
        sequence.seed = self.seed;
        sequence.eval_episodes = self.eval_episodes;
        sequence.shared_head = self.shared_head;
        let drivers = self.drivers.unwrap_or(1);
        if !(1..=transport::names::MAX_DRIVERS).contains(&drivers) {
            bail!("drivers: must be 1..={} (got {drivers})", transport::names::MAX_DRIVERS);
        }
        if drivers > 1 && self.num_envs.unwrap_or(1) < drivers {
            bail!("drivers: {drivers} drivers need num_envs >= {drivers} (one env each at least)");
        }
        if let Some(k) = self.num_envs {
            sequence.num_envs = k;
        }
        if let Some(e) = self.eval_every_steps {
            if e == 0 {
                bail!("eval_every_steps: must be positive");
            }
            sequence.eval_every_steps = e;
        }
        if let Some(c) = self.sac {
            sequence.sac = c;
        }
        if let Some(c) = self.ppo {
            sequence.ppo = c;
        }
        // No protocol default is decided here: what is not given keeps the
        // continual crate's default (the official code's, FIDELITY.md).
        if let Some(c) = self.distill {
            sequence.distill = c;
        }
        if let Some(c) = self.ewc {
            sequence.ewc = c;
        }
        if let Some(c) = self.clonex {
            sequence.clonex = c;
        }
        if let Some(c) = self.pandc {
            sequence.pandc = c;
        }
        sequence.validate(&continual::MetaWorldTasks).map_err(|e| anyhow::anyhow!("{e}"))?;
        if !self.hosts.is_empty() && self.nodes.is_none() {
            bail!("hosts: nodes are placed on hosts in the `nodes` section (`host:`), which this config lacks");
        }
        let nodes = self.nodes.as_deref().map(|n| validate_nodes(n, &self.method, &self.hosts)).transpose()?;
        Ok(LaunchConfig {
            nodes,
            drivers,
            sequence,
            name: self.name,
            tasks,
            method: self.method,
            algo: self.algo,
            network: self.network,
            steps_per_task: self.steps_per_task,
            seed: self.seed,
            eval_episodes: self.eval_episodes,
            out,
        })
    }
}

/// Budget overrides of a resolved config (a reduced budget, a tiny test):
/// `crl sequence`'s flags and an experiment spec's `overrides`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Overrides {
    pub steps_per_task: Option<u64>,
    pub eval_every_steps: Option<u64>,
    pub eval_episodes: Option<usize>,
}

impl Overrides {
    pub fn apply(&self, c: &mut continual::SequenceConfig) {
        if let Some(s) = self.steps_per_task {
            c.steps_per_task = s;
        }
        if let Some(s) = self.eval_every_steps {
            c.eval_every_steps = s;
        }
        if let Some(s) = self.eval_episodes {
            c.eval_episodes = s;
        }
    }
}

/// Reads and validates a launch config file.
pub fn load(path: &Path) -> Result<LaunchConfig> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let raw: RawLaunchConfig =
        serde_yaml_ng::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    raw.validate().with_context(|| format!("{}: invalid launch config", path.display()))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A launch config that leaves a section out gets the continual crate's
    /// defaults (the official protocol) for it: the launch layer decides no
    /// protocol of its own. (It once replaced R&D-PPO's distillation data,
    /// the official deterministic expert rollouts, with sampled ones.)
    #[test]
    fn omitted_sections_keep_the_protocol_defaults() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../launch_configs");
        for f in ["fig1_rnd_ppo.yaml", "hard_rnd_ppo.yaml", "hard_rnd_sac.yaml"] {
            let c = load(&root.join(f)).expect("shipped config");
            let d = continual::SequenceConfig::new("x", &["push"], c.sequence.method, c.sequence.algo, 1);
            assert_eq!(c.sequence.distill, d.distill, "{f}: distill");
            assert_eq!(c.sequence.distill.data, continual::DistillData::ExpertRollouts, "{f}");
            assert_eq!(c.sequence.ppo, d.ppo, "{f}: ppo");
            assert_eq!(c.sequence.sac, d.sac, "{f}: sac");
        }
    }

    const BASE: &str = "name: n\ntasks: [reach, push]\nmethod: rnd\nalgo: sac\nsteps_per_task: 10\n";

    pub(crate) fn with_nodes(method: &str, nodes: &str) -> Result<LaunchConfig> {
        let text = format!("{}nodes:\n{nodes}", BASE.replace("method: rnd", &format!("method: {method}")));
        let raw: RawLaunchConfig = serde_yaml_ng::from_str(&text)?;
        raw.validate()
    }

    pub(crate) const GRAPH: &str = "  - node: {pkg: crl, exec: sim_node, param: [{name: seed, value: 7}]}\n  - node: {pkg: crl, exec: learner}\n  - node:\n      pkg: crl\n      exec: policy_node\n      name: policy_a\n      remap: [{from: policy/act, to: act}]\n  - node: {pkg: crl, exec: coordinator_node}\n";

    /// A `nodes` section in ROS 2 launch-YAML shape resolves to the nodes'
    /// ROS arguments (the launcher's parameters are added by
    /// `graph_cmd::plan_config`, tested there).
    #[test]
    fn a_nodes_section_declares_the_graph() {
        let c = with_nodes("finetune", GRAPH).unwrap();
        let n = c.nodes.unwrap();
        assert_eq!(
            n.iter().map(|d| d.exec).collect::<Vec<_>>(),
            ["sim_node", "learner_node", "policy_node", "coordinator_node"]
        );
        assert_eq!(n[0].params, vec![("seed".to_string(), "7".to_string())]);
        assert_eq!(n[2].remap_args(), ["-r", "__node:=policy_a", "-r", "policy/act:=act"]);
    }

    #[test]
    fn a_bad_nodes_section_is_refused_naming_the_entry() {
        let bad = [
            ("  - node: {pkg: crl, exec: planner}\n", "nodes[0].exec: unknown node \"planner\""),
            ("  - node: {pkg: nav2, exec: sim_node}\n", "nodes[0].pkg: unknown package \"nav2\""),
            (
                "  - node: {pkg: crl, exec: sim, param: [{name: speed, value: 2}]}\n",
                "nodes[0].param[0]: sim_node has no parameter \"speed\"",
            ),
            (
                "  - node: {pkg: crl, exec: learner, param: [{name: config, value: x}]}\n",
                "nodes[0].param[0]: config is set by the launcher",
            ),
            ("  - node: {pkg: crl, exec: sim}\n", "exactly one coordinator_node"),
            (
                "  - node: {pkg: crl, exec: coordinator}\n  - node: {pkg: crl, exec: coordinator}\n",
                "nodes[1]: a second node named /crl/coordinator",
            ),
            (
                "  - node: {pkg: crl, exec: sim, namespace: 'bad ns'}\n  - node: {pkg: crl, exec: coordinator}\n",
                "nodes[0]",
            ),
            ("  - node: {pkg: crl, exec: sim, colour: red}\n", "unknown field `colour`"),
        ];
        for (nodes, want) in bad {
            let e = format!("{:#}", with_nodes("rnd", nodes).unwrap_err());
            assert!(e.contains(want), "{nodes}: {e}");
        }
        let e = format!(
            "{:#}",
            with_nodes("finetune", "  - node: {pkg: crl, exec: distiller}\n  - node: {pkg: crl, exec: coordinator}\n")
                .unwrap_err()
        );
        assert!(e.contains("nodes[0].exec: distiller_node serves R&D only"), "{e}");
    }

    fn with_hosts(hosts: &str, nodes: &str) -> Result<LaunchConfig> {
        let text = format!("{BASE}hosts:\n{hosts}nodes:\n{nodes}");
        let raw: RawLaunchConfig = serde_yaml_ng::from_str(&text)?;
        raw.validate()
    }

    /// Nodes placed on named hosts carry the host's command prefix; a host
    /// that is not declared, an empty prefix, or hosts without a `nodes`
    /// section are refused naming the field.
    #[test]
    fn nodes_are_placed_on_declared_hosts() {
        let hosts = "  arm: {exec_prefix: [ssh, -T, robot@arm-pc], crl: /opt/crl/bin/crl}\n  gpu: {exec_prefix: [ip, netns, exec, g]}\n";
        let c = with_hosts(
            hosts,
            "  - node: {pkg: crl, exec: sim, host: arm}\n  - node: {pkg: crl, exec: learner, host: gpu}\n  - node: {pkg: crl, exec: coordinator}\n",
        )
        .unwrap();
        let n = c.nodes.unwrap();
        let arm = n[0].host.as_ref().unwrap();
        assert_eq!(arm.name, "arm");
        assert_eq!(arm.exec_prefix, ["ssh", "-T", "robot@arm-pc"]);
        assert_eq!(arm.crl.as_deref(), Some("/opt/crl/bin/crl"));
        assert_eq!(n[1].host.as_ref().unwrap().exec_prefix, ["ip", "netns", "exec", "g"]);
        assert_eq!(n[2].host, None);
        let bad = [
            (
                hosts,
                "  - node: {pkg: crl, exec: sim, host: moon}\n  - node: {pkg: crl, exec: coordinator}\n",
                "nodes[0].host: no host \"moon\" in `hosts` (declared: arm, gpu)",
            ),
            ("  arm: {exec_prefix: []}\n", "  - node: {pkg: crl, exec: coordinator}\n", "hosts.arm.exec_prefix"),
            ("  arm: {prefix: [ssh]}\n", "  - node: {pkg: crl, exec: coordinator}\n", "unknown field `prefix`"),
        ];
        for (h, nodes, want) in bad {
            let e = format!("{:#}", with_hosts(h, nodes).unwrap_err());
            assert!(e.contains(want), "{h}{nodes}: {e}");
        }
        let raw: RawLaunchConfig =
            serde_yaml_ng::from_str(&format!("{BASE}hosts:\n  arm: {{exec_prefix: [ssh, arm]}}\n")).unwrap();
        let e = format!("{:#}", raw.validate().unwrap_err());
        assert!(e.contains("hosts: nodes are placed on hosts in the `nodes` section"), "{e}");
    }
}
