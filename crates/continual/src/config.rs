//! A continual-learning run's configuration: the sequence, the method, the
//! online algorithm, budgets, and each method's hyperparameters (defaults:
//! the paper's code, FACTS.md §1). Validated before anything runs.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::kl::KlSpace;
use crate::tasks::TaskSet;

/// Continual-learning method.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Same networks carried over, new head per task, buffer cleared.
    Finetune,
    /// Fine-tuning + EWC penalty on the actor.
    Ewc,
    /// Progress & Compress: active column with a lateral adaptor from the
    /// knowledge base, compressed into it by KL + online EWC.
    Pandc,
    /// ClonEx (SAC): BC on stored states + best-return exploration.
    Clonex,
    /// Plain behavioural cloning (ClonEx without the exploration; PPO).
    Bc,
    /// Reset & Distill.
    Rnd,
}

impl Method {
    /// All names, for messages.
    pub const NAMES: [&'static str; 6] = ["finetune", "ewc", "pandc", "clonex", "bc", "rnd"];
    /// The config name.
    pub fn name(self) -> &'static str {
        match self {
            Method::Finetune => "finetune",
            Method::Ewc => "ewc",
            Method::Pandc => "pandc",
            Method::Clonex => "clonex",
            Method::Bc => "bc",
            Method::Rnd => "rnd",
        }
    }
    /// Parses a config name.
    pub fn parse(s: &str) -> Result<Self> {
        serde_json::from_value(serde_json::Value::String(s.to_string()))
            .map_err(|_| Error::Config(format!("method: unknown {s:?}; expected one of {}", Self::NAMES.join(", "))))
    }
}

/// Online RL algorithm.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Algo {
    /// Soft Actor-Critic.
    Sac,
    /// PPO.
    Ppo,
}

impl Algo {
    /// The name papers print: "SAC", "PPO".
    pub fn label(self) -> &'static str {
        match self {
            Self::Sac => "SAC",
            Self::Ppo => "PPO",
        }
    }
    /// The config's spelling, as figures print it: "sac", "ppo".
    pub fn name(self) -> &'static str {
        match self {
            Self::Sac => "sac",
            Self::Ppo => "ppo",
        }
    }
}

/// Network options, combinable with any method.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum NetworkOption {
    /// Concatenated ReLU (width halved in front so layer outputs keep their width).
    Crelu,
    /// InFeR: a linear head on the last hidden layer of every network (SAC's
    /// actor and both critics, PPO's policy and value function) regressing
    /// 10x the initial network's head output (width: [`InferOutputs`]).
    Infer,
}

/// Output width of InFeR's linear head.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum InferOutputs {
    /// The last hidden width, 256 SAC / 128 PPO (the official `nn.Linear(
    /// feature_size, feature_size)`, sac.py l.295-301, vpg.py l.204-209).
    #[default]
    HiddenWidth,
    /// A fixed number of outputs (this repository's earlier choice: 10).
    Fixed(usize),
}

/// How EWC's Fisher is estimated for PPO.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum PpoFisher {
    /// The official ewc.py l.131-188: squared gradients of the clipped
    /// surrogate (old policy = the current one, GAE advantages from the value
    /// function, normalised per rollout batch) on deterministic rollouts,
    /// `ppo.epochs` epochs of `ppo.minibatch_size` minibatches, each
    /// gradient scaled by the minibatch size before squaring, summed and
    /// divided by `fisher_states`.
    #[default]
    ClippedSurrogate,
    /// This repository's earlier reading: squared gradients of the policy's
    /// log-likelihood of its own samples on sampled rollouts, batches of
    /// `fisher_batch`, averaged over the batches.
    LogLikelihood,
}

/// EWC hyperparameters.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct EwcConfig {
    /// States used for the Fisher (paper: 20k; SAC from the replay buffer,
    /// PPO from rollouts).
    pub fisher_states: usize,
    /// SAC (and PPO's `log_likelihood`): batch of each squared gradient,
    /// also its scale (paper: 20).
    pub fisher_batch: usize,
    /// Penalty coefficient (paper: 1.0).
    pub coefficient: f32,
    /// PPO's Fisher (paper: the clipped surrogate).
    pub ppo_fisher: PpoFisher,
    /// PPO's clipped-surrogate Fisher: states per rollout batch whose
    /// advantages are computed and normalised together (paper: 2000, ten
    /// batches for 20k states).
    pub ppo_rollout_states: usize,
}

impl Default for EwcConfig {
    fn default() -> Self {
        Self {
            fisher_states: 20_000,
            fisher_batch: 20,
            coefficient: 1.0,
            ppo_fisher: PpoFisher::ClippedSurrogate,
            ppo_rollout_states: 2_000,
        }
    }
}

/// ClonEx / BC hyperparameters.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct ClonexConfig {
    /// States stored per task with the policy's own outputs (paper: 10k).
    pub states_per_task: usize,
    /// BC minibatch (paper: 64).
    pub bc_batch_size: usize,
    /// Weight of the reverse-KL BC term.
    pub bc_weight: f32,
    /// Best-return exploration (SAC, ClonEx only): env steps at the start of
    /// each later task spent trying every previous head (paper: 1e4).
    pub exploration_steps: u64,
}

impl Default for ClonexConfig {
    fn default() -> Self {
        Self { states_per_task: 10_000, bc_batch_size: 64, bc_weight: 1.0, exploration_steps: 10_000 }
    }
}

/// How P&C's knowledge base reaches the active column.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum PandcLateral {
    /// The official pandc.py / multi_headed_mlp_module.py: from task 1 on, an
    /// adaptor `alpha * U relu(V f + c)` from the knowledge base's hidden
    /// layer l-1 into the active ACTOR's hidden layer l (l >= 1), on the
    /// actor-loss path only (rollouts, critics and the compression target see
    /// the plain active column); the knowledge base starts as a copy of the
    /// active actor, keeps one Adam, and its online-EWC Fisher is the SAC
    /// actor objective's (20k replay states, batches of 20, `(20 g)^2 /
    /// 20000`, running mean over tasks).
    #[default]
    Adaptors,
    /// This repository's earlier reading: the active column's input is the
    /// observation widened with the knowledge base's last hidden features
    /// (everywhere, critics included); separately initialised knowledge
    /// base, a fresh Adam per compression, log-likelihood Fisher summed with
    /// `fisher_decay`.
    InputFeatures,
}

/// Where the distillation states come from.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum DistillData {
    /// The online learner's replay buffer D_tau (the paper's text, SAC).
    ReplayBuffer,
    /// Deterministic rollouts of the online actor (the paper's code).
    ExpertRollouts,
    /// Episodes sampled from the online policy (the paper's text, PPO).
    SampledRollouts,
}

/// Distillation hyperparameters (defaults: the paper's code, FACTS.md §1).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct DistillConfig {
    /// Source of the distillation states.
    pub data: DistillData,
    /// Distillation states per task (paper: 1e6; capped by what the source has).
    pub data_size: usize,
    /// Epochs over the distillation states (paper: 5).
    pub epochs: usize,
    /// Minibatch size; `None`: 128 for SAC, 512 for PPO (paper).
    pub batch_size: Option<usize>,
    /// Adam learning rate (paper: 3e-4).
    pub lr: f32,
    /// Weight of the behavioural-cloning KL on the expert buffer (paper: 1.0).
    pub bc_weight: f32,
    /// States per task kept in the expert buffer (paper: 10,000).
    pub expert_states_per_task: usize,
    /// Which Gaussians every policy KL compares: R&D's distillation and BC,
    /// ClonEx's BC, P&C's compression (paper: the squashed mean with the
    /// pre-squash std; `pre_tanh` is the exact KL before the tanh).
    pub kl_space: KlSpace,
    /// Start the distiller's Adam afresh at every task (paper: kept).
    pub reset_optimizer_per_task: bool,
}

impl Default for DistillConfig {
    fn default() -> Self {
        Self {
            data: DistillData::ExpertRollouts,
            data_size: 1_000_000,
            epochs: 5,
            batch_size: None,
            lr: 3e-4,
            bc_weight: 1.0,
            expert_states_per_task: 10_000,
            kl_space: KlSpace::SquashedMean,
            reset_optimizer_per_task: false,
        }
    }
}

/// Progress & Compress hyperparameters.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct PandcConfig {
    /// Compression gradient steps per task (paper's code: 1e6 samples / 64).
    pub compression_steps: usize,
    /// Compression minibatch (paper: 64).
    pub batch_size: usize,
    /// Adam learning rate of the knowledge base.
    pub lr: f32,
    /// Online-EWC coefficient on the knowledge base (paper: 1; the official
    /// compress loss multiplies it in twice, the same at 1).
    pub ewc_coefficient: f32,
    /// States for the knowledge base's Fisher (paper: 20k).
    pub fisher_states: usize,
    /// Batch of each squared gradient (paper: 20).
    pub fisher_batch: usize,
    /// `input_features` only: online-EWC decay of the accumulated Fisher (1 = plain sum).
    pub fisher_decay: f32,
    /// How the knowledge base feeds the active column (paper: adaptors).
    pub lateral: PandcLateral,
}

impl Default for PandcConfig {
    fn default() -> Self {
        Self {
            compression_steps: 15_625,
            batch_size: 64,
            lr: 3e-4,
            ewc_coefficient: 1.0,
            fisher_states: 20_000,
            fisher_batch: 20,
            fisher_decay: 1.0,
            lateral: PandcLateral::Adaptors,
        }
    }
}

/// Everything a sequence run needs.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SequenceConfig {
    /// Run name.
    pub name: String,
    /// Task names in order.
    pub tasks: Vec<String>,
    /// Continual-learning method.
    pub method: Method,
    /// Online algorithm.
    pub algo: Algo,
    /// Network options.
    #[serde(default)]
    pub network: Vec<NetworkOption>,
    /// Width of InFeR's head when `network` has `infer` (default: the hidden width).
    #[serde(default)]
    pub infer_outputs: InferOutputs,
    /// One actor head shared by all tasks instead of one head per task (the
    /// paper: one per task). Tasks must then be told apart by their observations.
    #[serde(default)]
    pub shared_head: bool,
    /// Environments of the task stepped together while training: in-process,
    /// copies of the task's env; in the node graph, a driver serving that
    /// many, one message each way per step of all of them (the round trip
    /// paid once per `num_envs` env steps). 1 (the default): the paper's one
    /// env. PPO's iteration and SAC's update rounds keep their env steps;
    /// evaluations and the methods' own rollouts use one env.
    #[serde(default = "one_env", skip_serializing_if = "is_one_env")]
    pub num_envs: usize,
    /// Env steps per task (paper: 3e6).
    pub steps_per_task: u64,
    /// Env steps of each task when they differ (one per task; overrides
    /// `steps_per_task`). Use [`SequenceConfig::budget`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task_steps: Option<Vec<u64>>,
    /// Seed of everything (networks, exploration, goals).
    #[serde(default)]
    pub seed: u64,
    /// Evaluate every this many env steps of a task (paper: 1e5).
    #[serde(default = "default_eval_every")]
    pub eval_every_steps: u64,
    /// Deterministic episodes per task and evaluation (paper: 50).
    #[serde(default = "default_eval_episodes")]
    pub eval_episodes: usize,
    /// SAC hyperparameters (n_heads and network options are set by the runner).
    #[serde(default)]
    pub sac: rl::SacConfig,
    /// PPO hyperparameters.
    #[serde(default)]
    pub ppo: rl::PpoConfig,
    /// R&D distillation.
    #[serde(default)]
    pub distill: DistillConfig,
    /// EWC.
    #[serde(default)]
    pub ewc: EwcConfig,
    /// ClonEx / BC.
    #[serde(default)]
    pub clonex: ClonexConfig,
    /// P&C.
    #[serde(default)]
    pub pandc: PandcConfig,
    /// Start the first task from the final networks of another, finished run
    /// (its results directory): the two-task study's second task, which the
    /// official code runs as a one-task run that loads the first task's
    /// policy and critics and keeps training them. Fine-tuning only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init_from: Option<String>,
    /// With `init_from`: the parts of the loaded networks that are NOT taken
    /// from that run but keep this run's fresh initialisation (`actor`,
    /// `critic`, or PPO's `log_std`): a partial reset at the task switch
    /// (the paper's ablation of R&D's reset). Empty: everything is loaded.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub init_reset: Vec<rl::NetPart>,
}

fn one_env() -> usize {
    1
}
fn is_one_env(n: &usize) -> bool {
    *n == 1
}
/// The most env slots a config may ask for.
pub const MAX_ENVS: usize = 64;

fn default_eval_every() -> u64 {
    100_000
}
fn default_eval_episodes() -> usize {
    50
}

/// The index of `task` in `tasks`: the one place a task name becomes an
/// index, whether `tasks` is a run's sequence ([`SequenceConfig::task_index`])
/// or the head list of a set of weights (one task per head, in head order).
pub fn task_index(tasks: &[String], task: &str) -> Option<usize> {
    tasks.iter().position(|t| t == task)
}

impl SequenceConfig {
    /// The index of `task` in the sequence; the error lists the sequence's tasks.
    pub fn task_index(&self, task: &str) -> Result<usize> {
        task_index(&self.tasks, task)
            .ok_or_else(|| Error::UnknownTask { name: task.to_string(), known: self.tasks.join(", ") })
    }

    /// Actor heads: one per task, or one shared.
    pub fn n_heads(&self) -> usize {
        if self.shared_head {
            1
        } else {
            self.tasks.len()
        }
    }
    /// The actor head of task `i`.
    pub fn head(&self, i: usize) -> usize {
        if self.shared_head {
            0
        } else {
            i
        }
    }

    /// Reads a config written as JSON (what `crl run` hands every node of the
    /// graph through its `config` parameter); the error names the file.
    pub fn load_json(path: &std::path::Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        serde_json::from_slice(&bytes).map_err(|e| Error::Config(format!("{}: {e}", path.display())))
    }

    /// Env steps of task `i`.
    pub fn budget(&self, i: usize) -> u64 {
        self.task_steps.as_ref().and_then(|v| v.get(i).copied()).unwrap_or(self.steps_per_task)
    }

    /// Env steps of the whole sequence.
    pub fn total_steps(&self) -> u64 {
        (0..self.tasks.len()).map(|i| self.budget(i)).sum()
    }

    /// A config with the paper's defaults for everything not given.
    pub fn new(name: &str, tasks: &[&str], method: Method, algo: Algo, steps_per_task: u64) -> Self {
        Self {
            name: name.to_string(),
            tasks: tasks.iter().map(|s| s.to_string()).collect(),
            method,
            algo,
            network: Vec::new(),
            infer_outputs: InferOutputs::default(),
            shared_head: false,
            num_envs: 1,
            steps_per_task,
            task_steps: None,
            seed: 0,
            eval_every_steps: default_eval_every(),
            eval_episodes: default_eval_episodes(),
            sac: rl::SacConfig::default(),
            ppo: rl::PpoConfig::default(),
            distill: DistillConfig::default(),
            ewc: EwcConfig::default(),
            clonex: ClonexConfig::default(),
            pandc: PandcConfig::default(),
            init_from: None,
            init_reset: Vec::new(),
        }
    }

    /// `num_envs` divides what it must: each task's budget, the evaluation
    /// period, PPO's iteration, SAC's update round and warm-up (so every
    /// step of the training loop steps all slots, and a round of the paper's
    /// protocol is whole loop steps).
    fn validate_envs(&self) -> Result<()> {
        let k = self.num_envs;
        if k == 0 || k > MAX_ENVS {
            return Err(Error::Config(format!("num_envs: must be 1..={MAX_ENVS} (got {k})")));
        }
        let k64 = k as u64;
        let mut must: Vec<(String, u64)> = vec![("eval_every_steps".into(), self.eval_every_steps)];
        for i in 0..self.tasks.len() {
            let name = if self.task_steps.is_some() { format!("task_steps[{i}]") } else { "steps_per_task".into() };
            must.push((name, self.budget(i)));
        }
        match self.algo {
            Algo::Ppo => must.push(("ppo.steps_per_iteration".into(), self.ppo.steps_per_iteration as u64)),
            Algo::Sac => {
                must.push(("sac.update_every_steps".into(), self.sac.update_every_steps));
                must.push(("sac.warmup_steps".into(), self.sac.warmup_steps));
            }
        }
        if let Some((what, v)) = must.into_iter().find(|(_, v)| v % k64 != 0) {
            return Err(Error::Config(format!("num_envs: {k} must divide {what} ({v})")));
        }
        Ok(())
    }

    /// Checks every field against the task set; errors name the field.
    pub fn validate(&self, tasks: &dyn TaskSet) -> Result<()> {
        if self.name.trim().is_empty() {
            return Err(Error::Config("name: must not be empty".into()));
        }
        if self.tasks.is_empty() {
            return Err(Error::Config("tasks: the sequence is empty".into()));
        }
        for (i, t) in self.tasks.iter().enumerate() {
            tasks.check(t).map_err(|e| Error::Config(format!("tasks[{i}]: {e}")))?;
        }
        if self.steps_per_task == 0 {
            return Err(Error::Config("steps_per_task: must be positive".into()));
        }
        if let Some(v) = &self.task_steps {
            if v.len() != self.tasks.len() || v.contains(&0) {
                return Err(Error::Config(format!(
                    "task_steps: need one positive budget per task ({} tasks, got {v:?})",
                    self.tasks.len()
                )));
            }
        }
        self.validate_envs()?;
        if self.eval_episodes == 0 {
            return Err(Error::Config("eval_episodes: must be positive".into()));
        }
        if self.eval_every_steps == 0 {
            return Err(Error::Config("eval_every_steps: must be positive".into()));
        }
        match (self.method, self.algo) {
            (Method::Clonex, Algo::Ppo) => {
                return Err(Error::Config(
                    "method: clonex's best-return exploration is SAC-only (the paper uses bc for PPO)".into(),
                ))
            }
            (Method::Pandc, Algo::Ppo) => {
                return Err(Error::Config(
                    "method: pandc is implemented for SAC (the paper reports P&C with SAC only)".into(),
                ))
            }
            _ => {}
        }
        if self.infer_outputs == InferOutputs::Fixed(0) {
            return Err(Error::Config("infer_outputs: fixed width must be > 0".into()));
        }
        if self.algo == Algo::Ppo && self.distill.data == DistillData::ReplayBuffer && self.method == Method::Rnd {
            return Err(Error::Config(
                "distill.data: PPO has no replay buffer; use sampled_rollouts or expert_rollouts".into(),
            ));
        }
        if self.method == Method::Clonex || self.method == Method::Bc {
            if self.clonex.states_per_task == 0 || self.clonex.bc_batch_size == 0 {
                return Err(Error::Config("clonex: states_per_task and bc_batch_size must be > 0".into()));
            }
        }
        if self.method == Method::Ewc
            && (self.ewc.fisher_states == 0 || self.ewc.fisher_batch == 0 || self.ewc.ppo_rollout_states == 0)
        {
            return Err(Error::Config("ewc: fisher_states, fisher_batch and ppo_rollout_states must be > 0".into()));
        }
        if self.init_from.is_some() && self.method != Method::Finetune {
            return Err(Error::Config(format!(
                "init_from: only fine-tuning starts from another run's networks (method is {})",
                self.method.name()
            )));
        }
        if self.method == Method::Pandc && (self.pandc.batch_size == 0 || self.pandc.fisher_batch == 0) {
            return Err(Error::Config("pandc: batch_size and fisher_batch must be > 0".into()));
        }
        self.validate_init_reset()
    }

    fn validate_init_reset(&self) -> Result<()> {
        use rl::NetPart;
        let r = &self.init_reset;
        let bad = |why: &str| Err(Error::Config(format!("init_reset: {why}")));
        if r.is_empty() {
            return Ok(());
        }
        if self.init_from.is_none() {
            return bad("only with init_from (it says which loaded parts keep their fresh initialisation)");
        }
        if r.iter().enumerate().any(|(i, p)| r[..i].contains(p)) {
            return bad("a part is named twice");
        }
        if r.contains(&NetPart::LogStd) && r.contains(&NetPart::Actor) {
            return bad("log_std is a part of actor; name one of them");
        }
        if r.contains(&NetPart::LogStd) && self.algo != Algo::Ppo {
            return bad("log_std: only PPO learns a log-std vector (SAC's actor heads output it); reset actor");
        }
        Ok(())
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap
mod tests {
    use super::*;

    #[test]
    fn num_envs_must_divide_the_rounds_of_the_protocol() {
        let ppo = |k: usize| {
            let mut c = SequenceConfig::new("t", &["toy-a"], Method::Finetune, Algo::Ppo, 30_000);
            c.eval_every_steps = 15_000;
            c.num_envs = k;
            c.validate(&crate::tasks::ToyTasks).map_err(|e| e.to_string())
        };
        assert!(ppo(1).is_ok() && ppo(5).is_ok() && ppo(10).is_ok());
        assert_eq!(ppo(0).unwrap_err(), "config: num_envs: must be 1..=64 (got 0)");
        assert_eq!(ppo(65).unwrap_err(), "config: num_envs: must be 1..=64 (got 65)");
        assert_eq!(ppo(7).unwrap_err(), "config: num_envs: 7 must divide eval_every_steps (15000)");
        let mut sac = SequenceConfig::new("t", &["toy-a"], Method::Finetune, Algo::Sac, 20_000);
        sac.num_envs = 8;
        sac.eval_every_steps = 1000;
        let e = sac.validate(&crate::tasks::ToyTasks).unwrap_err().to_string();
        assert_eq!(e, "config: num_envs: 8 must divide sac.update_every_steps (500)");
        // The paper's one env is not written out, so configs from before the field read and compare the same.
        let one = serde_json::to_value(SequenceConfig::new("t", &["toy-a"], Method::Rnd, Algo::Sac, 10)).unwrap();
        assert!(one.get("num_envs").is_none());
    }

    #[test]
    fn init_reset_needs_init_from_and_parts_the_algorithm_has() {
        use rl::NetPart::*;
        let check = |algo: Algo, from: bool, reset: Vec<rl::NetPart>| {
            let mut c = SequenceConfig::new("t", &["toy-a"], Method::Finetune, algo, 30_000);
            c.init_from = from.then(|| "/runs/first".to_string());
            c.init_reset = reset;
            c.validate(&crate::tasks::ToyTasks).map_err(|e| e.to_string())
        };
        assert!(check(Algo::Ppo, true, vec![LogStd]).is_ok() && check(Algo::Sac, true, vec![Actor, Critic]).is_ok());
        assert!(check(Algo::Ppo, false, vec![Critic]).unwrap_err().contains("only with init_from"));
        assert!(check(Algo::Ppo, true, vec![Critic, Critic]).unwrap_err().contains("named twice"));
        assert!(check(Algo::Ppo, true, vec![Actor, LogStd]).unwrap_err().contains("part of actor"));
        assert!(check(Algo::Sac, true, vec![LogStd]).unwrap_err().contains("only PPO"));
        // Not written out when empty: configs from before the field read and compare the same.
        let c = SequenceConfig::new("t", &["toy-a"], Method::Finetune, Algo::Ppo, 10);
        assert!(serde_json::to_value(c).unwrap().get("init_reset").is_none());
    }

    #[test]
    fn a_task_name_becomes_its_index_in_the_sequence() {
        let cfg = SequenceConfig::new("t", &["reach", "push"], Method::Rnd, Algo::Sac, 10);
        assert_eq!(cfg.task_index("push").unwrap(), 1);
        let e = cfg.task_index("pick-place").unwrap_err();
        assert_eq!(e.to_string(), r#"unknown task "pick-place"; known tasks: reach, push"#);
        assert_eq!(task_index(&cfg.tasks, "reach"), Some(0));
    }
}
