//! The coordinator node: runs a sequence through the node graph and writes
//! the continual runner's results directory (`continual::results::write_results`).
//!
//! For each task i: `sim/switch_task`, `learner/switch_task` (reset for R&D),
//! `learner/train_task`; for R&D `distiller/distill`; then it waits until the
//! policy node serves the new weights (`policy/act` answers with
//! `policy_version`: what the policy node installed, for every method, where
//! `distiller/policy_info` only says what R&D's distiller sent) and
//! fills row i of R by evaluating every task through policy + driver:
//! `sim/switch_task`, `policy/engage`, `sim/reset` per episode while watching
//! `sim/observation` (scored as `crl sequence` scores it, `rl::evaluate`), `policy/engage(false)`. Publishes
//! `coordinator/results` (crl_msgs/Results) after every row.
//!
//! Faults: each step of a task (train, distil, deploy, evaluate one task)
//! is tried up to `task_attempts` times (default 3, backoff 2 s, 4 s, ...).
//! A step fails on an error answer, a timeout, or a restart of a node it
//! depends on, as `crl launch`'s supervisor reports it on `launch/events`
//! (crl_msgs/NodeEvent): the learner while it trains, the distiller while it
//! distils, the policy node or the driver while it is evaluated. A task
//! redone starts from the learner's and distiller's state before it (their
//! `state_dir`), so it trains and distils what it did the first time. With
//! `state_dir` the coordinator keeps its own position (`coordinator.json`:
//! the rows of R so far) after every task, and a restarted coordinator
//! continues at the next task; it first cancels every goal the learner runs
//! (what its previous incarnation left) and releases the policy node.
//!
//! Parameters: `config` (the run's `config.json`), `out` (results
//! directory), `state_dir` (optional), `task_attempts`.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use continual::results::{write_results, EvalPoint, RunReport};
use continual::runner::RunnerState;
use continual::Method;
use crl_msgs::crl_msgs::action::{TrainTask_Feedback, TrainTask_Goal, TrainTask_Result};
use crl_msgs::crl_msgs::msg::{NodeEvent, Observation, Results};
use crl_msgs::crl_msgs::srv::{
    Act_Request, Act_Response, Distill_Request, Distill_Response, Engage_Request, Engage_Response, Reset_Request,
    Reset_Response, SwitchTask_Request, SwitchTask_Response,
};
use transport::contract::WeightsMeta;
use transport::runtime::Shutdown;
use transport::{names, qos, BulkReceiver, BulkReceiverConfig, Client, Node, RosArgs};

/// Training a task can take hours at the paper's budgets.
const TRAIN_CALL: Duration = Duration::from_secs(7 * 24 * 3600);

fn block<F: std::future::Future>(f: F) -> F::Output {
    futures::executor::block_on(f)
}

/// An idempotent call (switch, reset, engage, act), repeated up to 4 times.
fn call_retry<Req, Resp>(c: &Client<Req, Resp>, req: Req) -> Result<Resp>
where
    Req: crl_msgs::RosMessage + Clone + 'static,
    Resp: crl_msgs::RosMessage + 'static,
{
    Ok(c.call_idempotent(req, Duration::from_secs(8), 4)?)
}

/// Waits (up to `total`) until `c` is matched with its server.
fn wait_ready<Req, Resp>(node: &Node, c: &Client<Req, Resp>, what: &str, total: Duration) -> Result<()>
where
    Req: crl_msgs::RosMessage + Clone + 'static,
    Resp: crl_msgs::RosMessage + 'static,
{
    c.wait_ready(node, total).with_context(|| format!("waiting for {what}: no server matched in {total:?}"))
}

struct Graph {
    /// `sim/switch_task` of every driver (driver 0's, then the others').
    sim_switch: Vec<Client<SwitchTask_Request, SwitchTask_Response>>,
    sim_reset: Client<Reset_Request, Reset_Response>,
    learner_switch: Client<SwitchTask_Request, SwitchTask_Response>,
    train: transport::ActionClient<TrainTask_Goal, TrainTask_Result, TrainTask_Feedback>,
    distill: Client<Distill_Request, Distill_Response>,
    engage: Client<Engage_Request, Engage_Response>,
    act: Client<Act_Request, Act_Response>,
    obs: transport::Subscription<Observation>,
    /// Stamps (wall, or `/clock` with `use_sim_time`).
    clock: transport::Clock,
    /// Node restarts reported by the supervisor.
    restarts: Restarts,
}

impl Graph {
    /// Every driver to `task`.
    fn switch_sim(&self, task: &str) -> Result<()> {
        for (j, c) in self.sim_switch.iter().enumerate() {
            let r = call_retry(c, SwitchTask_Request { task: task.into(), goal: vec![], reset_networks: false })?;
            if !r.ok {
                bail!(
                    "{} {task}: {} (known: {})",
                    names::driver(j, names::SIM_SWITCH_TASK),
                    r.message,
                    r.known_tasks.join(", ")
                );
            }
        }
        Ok(())
    }

    /// Success of the policy node on the driver's current task: scored by
    /// [`rl::evaluate`] over the episodes the coordinator watches ([`Watched`]),
    /// as `crl sequence` scores the in-process policy (success at any step;
    /// the run's evaluation seeds; repeated deterministic episodes played once).
    fn evaluate(&self, cfg: &continual::SequenceConfig, shutdown: &Shutdown) -> Result<rl::EvalResult> {
        let watch = self.restarts.watch(&["policy_node", "sim_node"]);
        let mut env = Watched { g: self, shutdown, at: (0, 0), watch };
        let seed = continual::seeds::evaluation(cfg.seed);
        Ok(rl::evaluate(&mut env, &mut |_, _| {}, cfg.eval_episodes, seed, metaworld::MAX_PATH_LENGTH)?)
    }

    fn wait_policy_version(&self, task: &str, version: u32) -> Result<()> {
        let t0 = Instant::now();
        loop {
            let r =
                call_retry(&self.act, Act_Request { task: task.into(), observation: vec![0.0; metaworld::OBS_DIM] })?;
            if r.ok && r.policy_version >= version {
                return Ok(());
            }
            if t0.elapsed() > Duration::from_secs(120) {
                let serves = if r.ok { format!("version {}", r.policy_version) } else { r.message };
                bail!("policy node still serves {serves} after 120 s; expected version {version}");
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

/// The driver as the coordinator sees it while the engaged policy node drives
/// it: a reset is `sim/reset`, a step is the driver's next observation of that
/// episode on `sim/observation` (the action is the policy node's answer; the
/// one passed in is not used).
struct Watched<'a> {
    g: &'a Graph,
    shutdown: &'a Shutdown,
    /// Episode and step of the last observation taken.
    at: (u32, u32),
    /// The policy node and the driver, as they were when the evaluation began.
    watch: Watch,
}

fn obs_f32(o: &Observation) -> Vec<f32> {
    o.observation.iter().map(|&v| v as f32).collect()
}

impl rl::Env for Watched<'_> {
    fn obs_dim(&self) -> usize {
        metaworld::OBS_DIM
    }
    fn act_dim(&self) -> usize {
        metaworld::ACT_DIM
    }
    fn reset(&mut self, seed: u64) -> std::result::Result<Vec<f32>, rl::EnvError> {
        // The message's seed is 32 bits wide (a fixed-goal reset does not use it).
        let r = call_retry(&self.g.sim_reset, Reset_Request { seed: seed as u32 })?;
        if !r.ok {
            return Err(format!("sim/reset: {}", r.message).into());
        }
        self.at = (r.observation.episode, r.observation.step);
        Ok(obs_f32(&r.observation))
    }
    fn step(&mut self, _action: &[f32]) -> std::result::Result<rl::Step, rl::EnvError> {
        let last = Instant::now();
        let mut ticker = transport::Ticker::new(Duration::from_millis(500));
        loop {
            if self.shutdown.is_set() {
                return Err("shutdown".into());
            }
            if let Some(who) = self.g.restarts.changed(&self.watch) {
                return Err(format!("evaluation: {who} restarted during it").into());
            }
            match ticker.block_race(self.g.obs.recv()) {
                Some(Ok((o, _))) if o.episode == self.at.0 && o.step > self.at.1 => {
                    self.at.1 = o.step;
                    return Ok(rl::Step {
                        obs: obs_f32(&o),
                        reward: o.reward as f32,
                        terminated: o.terminated,
                        truncated: o.truncated,
                        success: o.success,
                    });
                }
                Some(_) => {}
                None if last.elapsed() > Duration::from_secs(15) => {
                    return Err("evaluation: no observation for 15 s (is the policy node engaged and serving?)".into())
                }
                None => {}
            }
        }
    }
}

/// Sends the `learner/train_task` goal and waits for its result (an error
/// if the learner restarts meanwhile: the goal died with it).
fn train(g: &Graph, task: &str, budget_steps: u64, seed: u64) -> Result<TrainTask_Result> {
    let watch = g.restarts.watch(&["learner_node"]);
    let goal = TrainTask_Goal { task: task.into(), budget_steps, seed };
    let sent = block(g.train.send_goal(goal, Duration::from_secs(30)))?
        .map_err(|e| anyhow::anyhow!("learner/train_task {task}: {e} (the learner's log says why)"))?;
    let r = g.watching(&watch, g.train.result(&sent, TRAIN_CALL), "training")??;
    if r.status != transport::GoalEndStatus::Succeeded || !r.result.ok {
        bail!("learner/train_task {task}: {:?}: {}", r.status, r.result.message);
    }
    Ok(r.result)
}

/// Restarts of each node, as `crl launch`'s supervisor reports them
/// (`launch/events`; each event carries the node's count, so a lost or
/// repeated event changes nothing).
#[derive(Default)]
struct Restarts(std::sync::Mutex<std::collections::BTreeMap<String, u32>>);

/// The restart counts of some nodes at one moment.
struct Watch(Vec<(&'static str, u32)>);

impl Restarts {
    fn note(&self, e: &NodeEvent) {
        let mut m = self.0.lock().unwrap_or_else(|e| e.into_inner());
        let c = m.entry(e.node.clone()).or_default();
        *c = (*c).max(e.restarts);
    }
    fn count(&self, node: &str) -> u32 {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).get(node).copied().unwrap_or(0)
    }
    fn watch(&self, nodes: &[&'static str]) -> Watch {
        Watch(nodes.iter().map(|&n| (n, self.count(n))).collect())
    }
    /// The first watched node restarted since `w`.
    fn changed(&self, w: &Watch) -> Option<&'static str> {
        w.0.iter().find(|(n, c)| self.count(n) != *c).map(|(n, _)| *n)
    }
}

impl Graph {
    /// Runs `fut` to its end, or fails when a node of `w` restarts first.
    fn watching<F: std::future::Future>(&self, w: &Watch, fut: F, what: &str) -> Result<F::Output> {
        let mut fut = std::pin::pin!(fut);
        loop {
            if let Some(r) = block(transport::with_timeout(Duration::from_millis(300), fut.as_mut())) {
                return Ok(r);
            }
            if let Some(who) = self.restarts.changed(w) {
                bail!("{what}: {who} restarted meanwhile");
            }
        }
    }

    /// `learner/switch_task`, waiting while the learner is busy with a goal
    /// (one a previous coordinator sent, being canceled).
    fn switch_learner(&self, task: &str, reset: bool) -> Result<()> {
        let t0 = Instant::now();
        loop {
            let req = SwitchTask_Request { task: task.into(), goal: vec![], reset_networks: reset };
            let r = call_retry(&self.learner_switch, req)?;
            if r.ok {
                return Ok(());
            }
            if r.message != transport::contract::LEARNER_BUSY || t0.elapsed() > Duration::from_secs(3600) {
                bail!("learner/switch_task {task}: {}", r.message);
            }
            std::thread::sleep(Duration::from_millis(500));
        }
    }
}

/// Tries `f` up to `attempts` times, with a backoff of 2 s, 4 s, ... (at most 30 s).
fn attempt<T>(what: &str, attempts: u32, shutdown: &Shutdown, mut f: impl FnMut() -> Result<T>) -> Result<T> {
    let mut k = 1;
    loop {
        match f() {
            Ok(v) => return Ok(v),
            Err(e) if k < attempts && !shutdown.is_set() => {
                let backoff = Duration::from_secs((2u64 << (k - 1)).min(30));
                tracing::warn!(what, attempt = k, of = attempts, error = %format!("{e:#}"), backoff_s = backoff.as_secs(), "failed; trying again");
                let t = Instant::now();
                while t.elapsed() < backoff && !shutdown.is_set() {
                    std::thread::sleep(Duration::from_millis(100));
                }
                k += 1;
            }
            Err(e) => return Err(e.context(format!("{what} (attempt {k} of {attempts})"))),
        }
    }
}

/// The coordinator's position in the sequence, kept in `state_dir`.
struct Kept {
    dir: Option<PathBuf>,
}

impl Kept {
    const FILE: &'static str = "coordinator.json";

    /// The state a previous incarnation kept for `cfg` (`None`: start at task 0).
    fn load(&self, cfg: &continual::SequenceConfig) -> Result<Option<RunnerState>> {
        let Some(p) = self.dir.as_ref().map(|d| d.join(Self::FILE)).filter(|p| p.exists()) else { return Ok(None) };
        let v: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&p)?).with_context(|| format!("{} is damaged", p.display()))?;
        let diff = rl::checkpoint::config_diff(&v["config"], &serde_json::to_value(cfg)?);
        if !diff.is_empty() {
            bail!("{} was kept for another config ({}); remove it to start again", p.display(), diff.join("; "));
        }
        let st = serde_json::from_value(v["state"].clone()).with_context(|| format!("{} is damaged", p.display()))?;
        Ok(Some(st))
    }

    fn save(&self, cfg: &continual::SequenceConfig, st: &RunnerState) -> Result<()> {
        let Some(d) = &self.dir else { return Ok(()) };
        std::fs::create_dir_all(d).with_context(|| format!("parameter state_dir: {}", d.display()))?;
        let v = serde_json::json!({"config": cfg, "state": st});
        continual::store::write_atomic(&d.join(Self::FILE), serde_json::to_string_pretty(&v)?.as_bytes())?;
        tracing::info!(completed = st.completed, "position kept");
        Ok(())
    }
}

/// The node's parameters (anything else is refused at start; `crl` checks a
/// launch file's `nodes` section against them before starting anything).
pub const PARAMS: &[&str] = &[
    "config",
    "out",
    "state_dir",
    "task_attempts",
    names::DRIVERS_PARAM,
    transport::node::SERVICE_MAPPING_PARAM,
    transport::node::USE_SIM_TIME_PARAM,
];

/// Runs the sequence once; returns the report (the node then exits).
pub fn run(args: &RosArgs, shutdown: &Shutdown) -> Result<RunReport> {
    let mut node = Node::new("coordinator", args, None)?;
    node.params().check_known(PARAMS)?;
    let cfg = {
        let path = node.params().require_string("config")?;
        continual::SequenceConfig::load_json(std::path::Path::new(&path))
            .with_context(|| format!("parameter config: {path}"))?
    };
    let out = PathBuf::from(node.params().require_string("out")?);
    std::fs::create_dir_all(&out).with_context(|| format!("parameter out: {}", out.display()))?;
    let drivers = names::drivers(node.params())?;
    let kept = Kept { dir: node.params().optional_path("state_dir")? };
    let attempts = u32::try_from(node.params().u64("task_attempts", 3)?.clamp(1, 100)).unwrap_or(3);
    let events = node.subscription::<NodeEvent>(names::LAUNCH_EVENTS, qos::latched())?;
    let g = Graph {
        sim_switch: (0..drivers)
            .map(|j| node.client(&names::driver(j, names::SIM_SWITCH_TASK)))
            .collect::<transport::Result<_>>()?,
        sim_reset: node.client(names::SIM_RESET)?,
        learner_switch: node.client(names::LEARNER_SWITCH_TASK)?,
        train: node.action_client(names::LEARNER_TRAIN_TASK)?,
        distill: node.client(names::DISTILLER_DISTILL)?,
        engage: node.client(names::POLICY_ENGAGE)?,
        act: node.client(names::POLICY_ACT)?,
        obs: node.subscription(names::SIM_OBSERVATION, qos::control())?,
        clock: node.clock(),
        restarts: Restarts::default(),
    };
    let results = node.publisher::<Results>(names::COORDINATOR_RESULTS, qos::latched())?;
    let wait = Duration::from_secs(180);
    for (j, c) in g.sim_switch.iter().enumerate() {
        wait_ready(&node, c, &names::driver(j, names::SIM_SWITCH_TASK), wait)?;
    }
    wait_ready(&node, &g.sim_reset, "sim/reset", wait)?;
    wait_ready(&node, &g.learner_switch, "learner/switch_task", wait)?;
    // Long, non-idempotent calls are only sent once their server is matched.
    g.train.wait_ready(&mut node, wait).context("waiting for the learner/train_task action server")?;
    if cfg.method == Method::Rnd {
        wait_ready(&node, &g.distill, "distiller/distill", wait)?;
    }
    wait_ready(&node, &g.engage, "policy/engage", wait)?;
    wait_ready(&node, &g.act, "policy/act", wait)?;
    // The deployable policy as the policy node gets it (same topic), written to
    // `<out>/policy.safetensors` after every row, as `crl sequence` writes it.
    let weights_topic = names::deployable_weights(cfg.method == Method::Rnd);
    let deployable = BulkReceiver::new(&mut node, weights_topic, BulkReceiverConfig::default())?;
    let done = Shutdown::new();
    std::thread::scope(|s| {
        s.spawn(|| {
            while !done.is_set() && !shutdown.is_set() {
                let _ = block(transport::node::with_timeout(Duration::from_millis(300), deployable.next_event()));
            }
        });
        s.spawn(|| {
            while !done.is_set() && !shutdown.is_set() {
                if let Some(Ok((e, _))) = block(transport::node::with_timeout(Duration::from_millis(300), events.recv())) {
                    if e.event != "started" {
                        tracing::info!(node = %e.node, event = %e.event, restarts = e.restarts, status = %e.status, "supervisor");
                    }
                    g.restarts.note(&e);
                }
            }
        });
        let r = run_tasks(&cfg, &g, &out, &results, &deployable, shutdown, &kept, attempts);
        done.trigger();
        r
    })
    .inspect(|_| node.linger())
}

/// Writes the deployable policy of `version` (waiting up to 120 s for its transfer).
fn save_deployable(out: &std::path::Path, rx: &BulkReceiver, version: u32) -> Result<()> {
    let (t0, mut asked) = (Instant::now(), Instant::now());
    loop {
        if asked.elapsed() > Duration::from_secs(2) {
            // Not here yet (this coordinator restarted since it went out): ask again.
            asked = Instant::now();
            let _ = block(rx.request_latest());
        }
        if let Some(p) = rx.latest() {
            let meta = WeightsMeta::from_metadata(&p.metadata).context("deployable policy's metadata")?;
            if meta.version >= version {
                continual::store::write_atomic(&out.join(continual::results::POLICY_FILE), &p.data)?;
                return Ok(());
            }
        }
        if t0.elapsed() > Duration::from_secs(120) {
            bail!("deployable policy version {version}: no transfer in 120 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[allow(clippy::too_many_arguments)]
fn run_tasks(
    cfg: &continual::SequenceConfig,
    g: &Graph,
    out: &std::path::Path,
    results: &transport::Publisher<Results>,
    deployable: &BulkReceiver,
    shutdown: &Shutdown,
    kept: &Kept,
    attempts: u32,
) -> Result<RunReport> {
    let t0 = Instant::now();
    let mut st = match kept.load(cfg)? {
        Some(st) => {
            tracing::info!(completed = st.completed, "resuming after task {}", st.completed);
            st
        }
        None => RunnerState::default(),
    };
    let prior_secs = st.elapsed_secs;
    // What a previous coordinator may have left: a goal the learner still
    // runs, the policy node engaged. (Nothing to do on a fresh graph.)
    match block(g.train.cancel_all(Duration::from_secs(8))) {
        Ok(0) => {}
        Ok(k) => tracing::info!(goals = k, "canceled the learner's goals a previous coordinator left"),
        Err(e) => tracing::warn!(error = %e, "canceling the learner's goals"),
    }
    let _ = call_retry(&g.engage, Engage_Request { driver: String::new(), engage: false });
    let n = cfg.tasks.len();
    let mut report = None;
    for i in st.completed..n {
        let task = &cfg.tasks[i];
        tracing::info!(task = %task, index = i, "task start");
        let reset = cfg.method == Method::Rnd;
        let tr = attempt(&format!("training {task}"), attempts, shutdown, || {
            g.switch_sim(task)?;
            g.switch_learner(task, reset)?;
            train(g, task, cfg.budget(i), cfg.seed)
        })?;
        tracing::info!(task = %task, sps = format!("{:.0}", tr.steps_per_sec), online = tr.final_success_rate, "trained");
        let version = if cfg.method == Method::Rnd {
            attempt(&format!("distilling {task}"), attempts, shutdown, || {
                let watch = g.restarts.watch(&["distiller_node"]);
                let req = Distill_Request { task: task.clone(), data_transfer_id: tr.distill_transfer_id.clone() };
                let d = g.watching(&watch, g.distill.call(req, TRAIN_CALL), "distillation")??;
                if !d.ok {
                    bail!("distiller/distill {task}: {}", d.message);
                }
                Ok(d.policy_version)
            })?
        } else {
            i as u32 + 1
        };
        attempt(&format!("deploying version {version}"), attempts, shutdown, || {
            g.wait_policy_version(task, version)?;
            save_deployable(out, deployable, version)
        })?;
        let mut row = Vec::with_capacity(n);
        let mut played = Vec::with_capacity(n);
        for t in &cfg.tasks {
            let r = attempt(&format!("evaluating on {t}"), attempts, shutdown, || {
                g.wait_policy_version(task, version)?;
                g.switch_sim(t)?;
                let e = call_retry(&g.engage, Engage_Request { driver: String::new(), engage: true })?;
                if !e.ok {
                    bail!("policy/engage: {}", e.message);
                }
                let r = g.evaluate(cfg, shutdown);
                let _ = call_retry(&g.engage, Engage_Request { driver: String::new(), engage: false });
                r
            })?;
            row.push(r.success_rate);
            played.push(r.played);
        }
        tracing::info!(task = %task, row = ?row, episodes = cfg.eval_episodes, played = ?played, "row of R");
        let global_step: u64 = (0..=i).map(|k| cfg.budget(k)).sum();
        st.evals.push(EvalPoint {
            global_step,
            task_index: i,
            task_step: cfg.budget(i),
            success: row.clone(),
            online: tr.final_success_rate,
        });
        st.rows.push(row);
        st.online_final.push(tr.final_success_rate);
        st.online_curves.push(vec![tr.final_success_rate]);
        st.task_reports.push(
            serde_json::json!({"task": task, "train_steps_per_sec": tr.steps_per_sec, "policy_version": version}),
        );
        st.completed = i + 1;
        st.global_step = global_step;
        // Seconds over every incarnation.
        st.elapsed_secs = prior_secs + t0.elapsed().as_secs_f64();
        kept.save(cfg, &st)?;
        let rep = write_results(cfg, out, None, &st, 0.0)?;
        publish_results(g, results, cfg, i, &st, &rep);
        report = Some(rep);
    }
    match report {
        Some(r) => Ok(r),
        // Resumed after the last task: the results are what was kept.
        None if st.completed == n && n > 0 => Ok(write_results(cfg, out, None, &st, 0.0)?),
        None => bail!("empty sequence"),
    }
}

fn publish_results(
    g: &Graph,
    results: &transport::Publisher<Results>,
    cfg: &continual::SequenceConfig,
    i: usize,
    st: &RunnerState,
    rep: &RunReport,
) {
    let _ = results.publish(Results {
        header: crl_msgs::std_msgs::msg::Header { stamp: g.clock.now(), frame_id: String::new() },
        method: cfg.method.name().into(),
        sequence: cfg.name.clone(),
        after_task: i as u32,
        tasks: cfg.tasks.clone(),
        success_matrix: st.rows.iter().flatten().copied().collect(),
        average_success: rep.summary.average_success.unwrap_or(f64::NAN),
        negative_transfer: rep.summary.negative_transfer.unwrap_or(f64::NAN),
        forgetting: rep.summary.forgetting.unwrap_or(f64::NAN),
    });
}
