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
        Ok(LaunchConfig {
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
    let raw: RawLaunchConfig = serde_yaml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    raw.validate().with_context(|| format!("{}: invalid launch config", path.display()))
}

#[cfg(test)]
mod tests {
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
}
