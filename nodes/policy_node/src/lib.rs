//! The policy node: serves the deployable policy.
//!
//! - Policy source (`policy` parameter): `offline` (default) — the R&D
//!   offline actor as it arrives on the bulk topic `weights_topic` (default
//!   `distiller/offline_actor`; `learner/online_actor` serves a fine-tuned
//!   learner), or from the `weights` file with `tasks`; `scripted` — Meta-World's
//!   scripted experts (a reference policy for driver tests).
//! - `policy/act` service: one observation of a task in, the deterministic
//!   action out with the version of the weights that computed it
//!   (`policy_version`, from the weights' metadata); ok=false with a reason
//!   for an unknown task, a wrong length, NaN, or no policy yet.
//! - Topic mode: after `policy/engage` (engage=true) it asks the driver
//!   (`sim/engage`) to accept its actions, then answers every live
//!   `sim/observation` with a `sim/action` for the same (episode, step).
//! - Hot swap: a new offline actor replaces the served one only after the
//!   transfer's SHA-256 verified (transport) and the weights parsed with the
//!   right shapes and head count (rl); otherwise the old one keeps serving.
//! - `deterministic` (default true; settable at run time, `ros2 param set
//!   /crl/policy deterministic false`): the offline actor's mean action, or
//!   a draw from its Gaussian (squashed the same way; one ChaCha8 stream
//!   seeded 0 per node start). The scripted experts are deterministic either way.
//! - Lifecycle (REP-2006, `transport::lifecycle`): only `active` acts: in
//!   `unconfigured` and `inactive` `policy/act` and `policy/engage` refuse and
//!   observations go unanswered (counted as `inactive`); weights still install
//!   in any state; `deactivate` stops answering observations at once (the
//!   driver keeps this node engaged and waits); `shutdown` stops the node.
//!   `autostart:=true` (default) configures and activates at start.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use crl_msgs::crl_msgs::msg::{Action, Observation};
use crl_msgs::crl_msgs::srv::{Act_Request, Act_Response, Engage_Request, Engage_Response};
use rl::GaussianPolicy;
use transport::contract::WeightsMeta;
use transport::lifecycle::{self, Lifecycle, Managed};
use transport::runtime::{serve_until, Shutdown};
use transport::{names, qos, BulkEvent, BulkReceiver, BulkReceiverConfig, Node, RosArgs};

/// Counters of the node.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct PolicyStats {
    /// `policy/act` calls answered with an action.
    pub act_ok: u64,
    /// `policy/act` calls refused (unknown task, bad observation, no policy).
    pub act_refused: u64,
    /// Actions published in topic mode.
    pub actions_published: u64,
    /// Observations answered already, received again (dropped).
    pub observations_repeated: u64,
    /// Actions sent again (no next observation in time, [`transport::Rto::lockstep`]).
    pub actions_resent: u64,
    /// Observations ignored in topic mode (unknown task, bad length/NaN, episode over).
    pub observations_ignored: u64,
    /// Weight sets installed.
    pub swaps: u64,
    /// Weight sets refused (hash, shapes, metadata); the old policy kept serving.
    pub rejected_weights: u64,
    /// Observations and `policy/act` calls not answered because the node was not `active`.
    pub inactive: u64,
}

enum Served {
    None,
    Offline { actor: Box<dyn GaussianPolicy>, meta: WeightsMeta },
    Scripted,
}

struct State {
    served: Served,
    engaged: bool,
    stats: PolicyStats,
    obs_dim: usize,
    /// The Gaussian's mean (true), or a draw from it with `rng` (false).
    deterministic: bool,
    rng: rand_chacha::ChaCha8Rng,
}

impl State {
    /// The version of the served weights (0: scripted, none, or a weights file).
    fn version(&self) -> u32 {
        match &self.served {
            Served::Offline { meta, .. } => meta.version,
            Served::Scripted | Served::None => 0,
        }
    }
    fn act(&mut self, task: &str, obs: &[f64]) -> std::result::Result<Vec<f64>, String> {
        if obs.len() != self.obs_dim {
            return Err(format!("observation has {} values, expected {}", obs.len(), self.obs_dim));
        }
        if obs.iter().any(|v| !v.is_finite()) {
            return Err("observation has NaN or infinite values".into());
        }
        match &mut self.served {
            Served::None => Err("no policy yet (waiting for distiller/offline_actor)".into()),
            Served::Scripted => {
                let p = metaworld::policies::scripted(task).map_err(|e| e.to_string())?;
                let o: metaworld::Obs = obs.try_into().map_err(|_| "observation length".to_string())?;
                Ok(p.act(&o).to_vec())
            }
            Served::Offline { actor, meta } => {
                let head = continual::task_index(&meta.tasks, task)
                    .ok_or_else(|| format!("task {task:?} has no head; the policy knows {}", meta.tasks.join(", ")))?;
                let o: Vec<f32> = obs.iter().map(|&v| v as f32).collect();
                let mut a = vec![0.0f32; actor.act_dim()];
                if self.deterministic {
                    actor.act_deterministic(&o, head, &mut a);
                } else {
                    actor.act_sampled(&o, head, &mut self.rng, &mut a);
                }
                Ok(a.iter().map(|&v| f64::from(v)).collect())
            }
        }
    }
}

/// Checks and builds the served policy from verified bytes + metadata: SAC's
/// actor (R&D's offline actor, a fine-tuned SAC learner) or PPO's policy,
/// with the node's observation width and one head per named task.
pub fn load_offline(bytes: &[u8], metadata: &str, obs_dim: usize) -> Result<(Box<dyn GaussianPolicy>, WeightsMeta)> {
    let meta = WeightsMeta::from_metadata(metadata).context("weights metadata")?;
    let actor = rl::policy_from_safetensors(bytes).context("offline actor weights")?;
    anyhow::ensure!(
        actor.obs_dim() == obs_dim,
        "offline actor takes {} observation values, this node serves {obs_dim}",
        actor.obs_dim()
    );
    anyhow::ensure!(
        actor.act_dim() == metaworld::ACT_DIM,
        "offline actor gives {} action values, the driver takes {}",
        actor.act_dim(),
        metaworld::ACT_DIM
    );
    anyhow::ensure!(
        actor.n_heads() == meta.tasks.len(),
        "offline actor has {} heads for {} tasks",
        actor.n_heads(),
        meta.tasks.len()
    );
    Ok((actor, meta))
}

/// The node's parameters (anything else is refused at start; `crl` checks a
/// launch file's `nodes` section against them before starting anything).
pub const PARAMS: &[&str] = &[
    "policy",
    "weights",
    "tasks",
    "obs_dim",
    "weights_topic",
    "deterministic",
    transport::lifecycle::AUTOSTART_PARAM,
    transport::node::SERVICE_MAPPING_PARAM,
    transport::node::USE_SIM_TIME_PARAM,
];

/// The policy node's lifecycle callbacks.
struct Hooks(Arc<Mutex<State>>);

impl Managed for Hooks {
    /// Stops answering observations (the driver is not told: it waits).
    fn on_deactivate(&mut self) -> lifecycle::Outcome {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).engaged = false;
        Ok(())
    }

    fn on_shutdown(&mut self, _from: lifecycle::Primary) -> lifecycle::Outcome {
        self.on_deactivate()
    }
}

/// Why a service that needs `active` refuses in `state`.
fn not_active(what: &str, state: lifecycle::Primary) -> String {
    format!("{what}: the policy node is {} (lifecycle): activate it first", state.label())
}

/// Runs the node until `shutdown` (or a lifecycle shutdown).
pub fn run(args: &RosArgs, shutdown: &Shutdown) -> Result<PolicyStats> {
    let mut node = Node::new("policy", args, None)?;
    let clock = node.clock();
    let p = node.params().clone();
    p.check_known(PARAMS)?;
    let weights_topic = p.string("weights_topic", names::DISTILLER_OFFLINE_ACTOR)?;
    let kind = p.string("policy", "offline")?;
    let obs_dim = p.u64("obs_dim", metaworld::OBS_DIM as u64)? as usize;
    let served = match kind.as_str() {
        "scripted" => Served::Scripted,
        "offline" => match p.get("weights") {
            Some(_) => {
                let path = p.require_string("weights")?;
                let tasks = p.string_array("tasks", Vec::new())?;
                let bytes = std::fs::read(&path).with_context(|| format!("parameter weights: {path}"))?;
                let meta = WeightsMeta { tasks, version: 0, trained: None }.to_metadata();
                let (actor, meta) = load_offline(&bytes, &meta, obs_dim).context("parameter weights")?;
                Served::Offline { actor, meta }
            }
            None => Served::None,
        },
        other => anyhow::bail!("parameter policy: {other:?} is not offline or scripted"),
    };
    let me = node.fully_qualified_name();
    let deterministic = p.bool("deterministic", true)?;
    let state = Arc::new(Mutex::new(State {
        served,
        engaged: false,
        stats: PolicyStats::default(),
        obs_dim,
        deterministic,
        rng: rand::SeedableRng::seed_from_u64(0),
    }));
    let st = state.clone();
    node.settable("deterministic", move |v| match v {
        transport::ros_args::ParamValue::Bool(b) => {
            st.lock().unwrap_or_else(|e| e.into_inner()).deterministic = *b;
            Ok(())
        }
        other => Err(format!("deterministic: expected a bool, got {other:?}")),
    });
    let act_srv = node.server::<Act_Request, Act_Response>(names::POLICY_ACT)?;
    let engage_srv = node.server::<Engage_Request, Engage_Response>(names::POLICY_ENGAGE)?;
    let sim_engage = node.client::<Engage_Request, Engage_Response>(names::SIM_ENGAGE)?;
    let obs_sub = node.subscription::<Observation>(names::SIM_OBSERVATION, qos::control())?;
    let act_pub = node.publisher::<Action>(names::SIM_ACTION, qos::control())?;
    let weights = BulkReceiver::new(&mut node, &weights_topic, BulkReceiverConfig::default())?;
    let lc = Lifecycle::new(&mut node, Box::new(Hooks(state.clone())), shutdown)?;
    let lstate = lc.state();
    lc.autostart(&node)?;
    // The loops stop on finalized too, which leaves the launcher's flag alone.
    let shutdown = lc.finalized();
    tracing::info!(policy = %kind, state = lstate.get().label(), "policy ready");

    std::thread::scope(|s| -> Result<()> {
        lc.serve(s);
        let (st, sd, ls) = (state.clone(), shutdown.clone(), lstate.clone());
        s.spawn(move || {
            serve_until(&act_srv, &sd, |req| {
                let mut g = st.lock().unwrap_or_else(|e| e.into_inner());
                if !ls.is_active() {
                    g.stats.inactive += 1;
                    let message = not_active("act", ls.get());
                    return Act_Response { ok: false, message, action: Vec::new(), policy_version: g.version() };
                }
                match g.act(&req.task, &req.observation) {
                    Ok(action) => {
                        g.stats.act_ok += 1;
                        Act_Response { ok: true, message: String::new(), action, policy_version: g.version() }
                    }
                    Err(m) => {
                        g.stats.act_refused += 1;
                        Act_Response { ok: false, message: m, action: Vec::new(), policy_version: g.version() }
                    }
                }
            })
        });
        let (st, sd, me2, ls) = (state.clone(), shutdown.clone(), me.clone(), lstate.clone());
        s.spawn(move || {
            serve_until(&engage_srv, &sd, |req| {
                if req.engage && !ls.is_active() {
                    return Engage_Response {
                        ok: false,
                        message: not_active("engage", ls.get()),
                        driver: String::new(),
                    };
                }
                // Ask the driver first; only then start answering observations.
                let r = futures::executor::block_on(
                    sim_engage.call(Engage_Request { driver: me2.clone(), engage: req.engage }, Duration::from_secs(5)),
                );
                match r {
                    Ok(resp) if resp.ok => {
                        let mut g = st.lock().unwrap_or_else(|e| e.into_inner());
                        g.engaged = req.engage && resp.driver == me2;
                        Engage_Response { ok: true, message: String::new(), driver: resp.driver }
                    }
                    Ok(resp) => Engage_Response { ok: false, message: resp.message, driver: resp.driver },
                    Err(e) => Engage_Response { ok: false, message: format!("sim/engage: {e}"), driver: String::new() },
                }
            })
        });
        let (st, sd) = (state.clone(), shutdown.clone());
        let weights = &weights;
        s.spawn(move || {
            let mut asked: Option<Instant> = None;
            while !sd.is_set() {
                // Serving nothing yet (a restarted policy node, or one started
                // after the weights went out): ask for the latest transfer, as
                // a late joiner does, every 2 s until one comes.
                let idle = matches!(st.lock().unwrap_or_else(|e| e.into_inner()).served, Served::None);
                if idle && asked.is_none_or(|t| t.elapsed() > Duration::from_secs(2)) {
                    asked = Some(Instant::now());
                    let _ = futures::executor::block_on(weights.request_latest());
                }
                let ev = futures::executor::block_on(transport::node::with_timeout(
                    Duration::from_millis(300),
                    weights.next_event(),
                ));
                let mut g = st.lock().unwrap_or_else(|e| e.into_inner());
                match ev {
                    None => {}
                    Some(Ok(BulkEvent::Complete(payload))) => match load_offline(&payload.data, &payload.metadata, obs_dim) {
                        Ok((actor, meta)) => {
                            tracing::info!(version = meta.version, tasks = ?meta.tasks, transfer = %payload.transfer_id, "offline actor installed");
                            g.served = Served::Offline { actor, meta };
                            g.stats.swaps += 1;
                        }
                        Err(e) => {
                            tracing::warn!(error = %format!("{e:#}"), "offline actor refused; the previous policy keeps serving");
                            g.stats.rejected_weights += 1;
                        }
                    },
                    Some(Ok(BulkEvent::Rejected(e))) => {
                        tracing::warn!(error = %e, "offline actor transfer rejected; the previous policy keeps serving");
                        g.stats.rejected_weights += 1;
                    }
                    Some(Err(e)) => tracing::warn!(error = %e, "offline actor topic"),
                }
            }
        });
        // Topic mode (one timer for the idle wake-ups, not one per observation).
        let mut ticker = transport::Ticker::new(transport::Rto::LOCKSTEP_MIN / 2);
        // The last action sent, when, and whether it went out again: sent
        // again when the next observation is late (lost on a lossy link; the
        // driver answers a repeat of the step it took).
        let mut last: Option<(Action, Instant, bool)> = None;
        let mut rto = transport::Rto::lockstep();
        let mut sent_at = Instant::now();
        while !shutdown.is_set() {
            let Some(r) = ticker.block_race(obs_sub.recv()) else {
                let engaged = state.lock().unwrap_or_else(|e| e.into_inner()).engaged;
                match &mut last {
                    Some((a, at, repeated)) if engaged && at.elapsed() > rto.timeout() => {
                        if act_pub.publish(a.clone()).is_ok() {
                            state.lock().unwrap_or_else(|e| e.into_inner()).stats.actions_resent += 1;
                        }
                        *at = Instant::now();
                        *repeated = true;
                    }
                    Some(_) if !engaged => last = None,
                    _ => {}
                }
                continue;
            };
            let Ok((o, _)) = r else { continue };
            let mut g = state.lock().unwrap_or_else(|e| e.into_inner());
            if !g.engaged {
                continue;
            }
            if !lstate.is_active() {
                g.stats.inactive += 1;
                continue;
            }
            if let Some((a, _, _)) = &last {
                if a.episode == o.episode && o.step <= a.step {
                    // An observation answered already, again (the driver
                    // answering a repeat): acting on it twice would make every
                    // later step a repeat too.
                    g.stats.observations_repeated += 1;
                    continue;
                }
            }
            if let Some((a, _, repeated)) = &last {
                if a.episode != o.episode || o.step > a.step {
                    if !repeated && a.episode == o.episode && o.step == a.step + 1 {
                        rto.observe(sent_at.elapsed());
                    }
                    last = None;
                }
            }
            if o.truncated || o.terminated {
                continue;
            }
            match g.act(&o.task, &o.observation) {
                Ok(action) => {
                    let msg = Action {
                        header: crl_msgs::std_msgs::msg::Header { stamp: clock.now(), frame_id: String::new() },
                        episode: o.episode,
                        step: o.step,
                        action,
                        source: me.clone(),
                    };
                    if let Err(e) = act_pub.publish(msg.clone()) {
                        tracing::warn!(error = %e, "sim/action");
                    } else {
                        g.stats.actions_published += 1;
                        sent_at = Instant::now();
                        last = Some((msg, sent_at, false));
                    }
                }
                Err(m) => {
                    g.stats.observations_ignored += 1;
                    tracing::debug!(reason = %m, "observation ignored");
                }
            }
        }
        Ok(())
    })?;
    if lstate.get() == lifecycle::Primary::Finalized {
        // The answer to the shutdown call is still on its way.
        node.linger();
    }
    let st = state.lock().unwrap_or_else(|e| e.into_inner()).stats.clone();
    Ok(st)
}
