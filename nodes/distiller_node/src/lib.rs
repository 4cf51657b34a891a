//! The distiller node: R&D's offline actor and expert buffer
//! (`continual::Distiller`) behind DDS.
//!
//! - Receives the learner's bulk transfers `learner/online_actor` (safetensors
//!   of the online actor) and `learner/distill_data` (states with the online
//!   Gaussian), each verified by SHA-256 before use.
//! - `distiller/distill` (crl_msgs/Distill: task + the data transfer id):
//!   waits for that transfer and for the online actor that labelled it (the
//!   same task index and learner version in `WeightsMeta`), distils (forward KL + BC reverse KL on the
//!   expert buffer; a copy of the expert for the first task), publishes the
//!   offline actor on the bulk topic `distiller/offline_actor` (metadata:
//!   `transport::contract::WeightsMeta`, head tasks and version) and `distiller/policy_info` (latched).
//!
//! Parameters: `config` (the run's `config.json`), `wait_secs` (how long a
//! distill call waits for its data and online actor, default 120; a
//! transfer not here after 2 s is asked for again, as a late joiner does:
//! a restarted distiller gets the learner's latest data and actor),
//! `state_dir` (optional: the distiller's state after every task,
//! `after_<k>/` with `continual::checkpoint`'s layout and
//! `distiller_node.json` (its RNG); a restarted distiller resumes from the
//! newest, and a distill call for a task it has already distilled first goes
//! back to the state before that task, so a task redone after a fault
//! distils exactly what it distilled the first time).

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use continual::distill::{DistillSet, Distiller};
use continual::{Method, SequenceConfig};
use crl_msgs::crl_msgs::msg::PolicyInfo;
use crl_msgs::crl_msgs::srv::{Distill_Request, Distill_Response};
use rand::SeedableRng;
use transport::bulk::Payload;
use transport::contract::{DistillDataMeta, WeightsMeta, KIND_WEIGHTS};
use transport::runtime::{serve_until, Shutdown};
use transport::{names, qos, BulkEvent, BulkReceiver, BulkReceiverConfig, BulkSender, BulkSenderConfig, Node, RosArgs};

/// Counters.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct DistillerStats {
    /// Tasks distilled.
    pub distilled: u32,
    /// Transfers rejected (hash, truncation) or unusable (shapes).
    pub rejected: u64,
}

fn parse_data(p: &Payload) -> Result<DistillSet> {
    DistillSet::from_bytes(&p.data, metaworld::OBS_DIM, metaworld::ACT_DIM).context("distill data")
}

/// The node's parameters (anything else is refused at start; `crl` checks a
/// launch file's `nodes` section against them before starting anything).
pub const PARAMS: &[&str] =
    &["config", "wait_secs", "state_dir", transport::node::SERVICE_MAPPING_PARAM, transport::node::USE_SIM_TIME_PARAM];

/// Runs the node until `shutdown`.
pub fn run(args: &RosArgs, shutdown: &Shutdown) -> Result<DistillerStats> {
    let mut node = Node::new("distiller", args, None)?;
    let clock = node.clock();
    node.params().check_known(PARAMS)?;
    let cfg: SequenceConfig = {
        let path = node.params().require_string("config")?;
        continual::SequenceConfig::load_json(std::path::Path::new(&path))
            .with_context(|| format!("parameter config: {path}"))?
    };
    if cfg.method != Method::Rnd {
        bail!("distiller_node is R&D's; the config's method is {}", cfg.method.name());
    }
    let wait = Duration::from_secs(node.params().u64("wait_secs", 120)?);
    let state_dir = node.params().optional_path("state_dir")?;
    let mut kept = Kept::fresh(&cfg)?;
    if let Some(k) = state_dir.as_deref().and_then(Kept::newest) {
        kept = Kept::load(&cfg, state_dir.as_deref(), k)?;
        tracing::info!(completed = k, "resumed from the state after task {k}");
    }
    let kept = Mutex::new(kept);
    let online_rx = BulkReceiver::new(&mut node, names::LEARNER_ONLINE_ACTOR, BulkReceiverConfig::default())?;
    let data_rx = BulkReceiver::new(&mut node, names::LEARNER_DISTILL_DATA, BulkReceiverConfig::default())?;
    let offline_tx = BulkSender::new(&mut node, names::DISTILLER_OFFLINE_ACTOR, BulkSenderConfig::default())?;
    let info = node.publisher::<PolicyInfo>(names::DISTILLER_POLICY_INFO, qos::latched())?;
    let srv = node.server::<Distill_Request, Distill_Response>(names::DISTILLER_DISTILL)?;
    let stats = Arc::new(Mutex::new(DistillerStats::default()));
    tracing::info!(tasks = ?cfg.tasks, "distiller ready");
    std::thread::scope(|s| {
        for rx in [&online_rx, &data_rx] {
            let st = stats.clone();
            s.spawn(move || {
                while !shutdown.is_set() {
                    if let Some(Ok(BulkEvent::Rejected(e))) = futures::executor::block_on(
                        transport::node::with_timeout(Duration::from_millis(300), rx.next_event()),
                    ) {
                        tracing::warn!(error = %e, "transfer rejected");
                        st.lock().unwrap_or_else(|e| e.into_inner()).rejected += 1;
                    }
                }
            });
        }
        s.spawn(|| futures::executor::block_on(offline_tx.serve_requests_until(shutdown)));
        serve_until(&srv, shutdown, |req| {
            let r = (|| -> Result<u32> {
                let i =
                    cfg.task_index(&req.task).with_context(|| format!("task {:?} is not in the sequence", req.task))?;
                let t0 = Instant::now();
                let mut asked = Instant::now();
                // Not here after 2 s (this distiller restarted, or the transfer
                // was lost): ask the learner for its latest again.
                let ask_again = |asked: &mut Instant, rx: &BulkReceiver| {
                    if asked.elapsed() > Duration::from_secs(2) {
                        *asked = Instant::now();
                        let _ = futures::executor::block_on(rx.request_latest());
                    }
                };
                let data = loop {
                    match data_rx.latest() {
                        Some(p) if p.transfer_id == req.data_transfer_id => break p,
                        _ if t0.elapsed() > wait => {
                            bail!("distill data {} did not arrive in {wait:?}", req.data_transfer_id)
                        }
                        _ => {
                            ask_again(&mut asked, &data_rx);
                            std::thread::sleep(Duration::from_millis(50))
                        }
                    }
                };
                let meta = DistillDataMeta::from_metadata(&data.metadata)?;
                // The online actor that labelled the data: trained on the same task,
                // of the same learner version (an older actor of that task, or one
                // still on its way, is never taken in its place).
                let labelled_it = |p: &Payload| {
                    WeightsMeta::from_metadata(&p.metadata).is_ok_and(|m| {
                        m.version == meta.version && m.trained.is_some_and(|t| t.index == meta.task.index)
                    })
                };
                let online_p = loop {
                    match online_rx.latest() {
                        Some(p) if labelled_it(&p) => break p,
                        _ if t0.elapsed() > wait => {
                            bail!("online actor for task {i} (version {}) did not arrive in {wait:?}", meta.version)
                        }
                        _ => {
                            ask_again(&mut asked, &online_rx);
                            std::thread::sleep(Duration::from_millis(50))
                        }
                    }
                };
                // SAC's actor or PPO's policy, by the weights' format.
                let mut online = rl::policy_from_safetensors(&online_p.data).context("online actor")?;
                let set = parse_data(&data)?;
                let mut k = kept.lock().unwrap_or_else(|e| e.into_inner());
                if state_dir.is_some() && k.d.heads_done.len() != i {
                    // A task redone after a fault: from the state before it, as the first time.
                    tracing::info!(task = %req.task, index = i, completed = k.d.heads_done.len(), "going back to the state before it");
                    *k = Kept::load(&cfg, state_dir.as_deref(), i)?;
                }
                let Kept { d, rng } = &mut *k;
                let st = d.distill(online.as_mut(), 0, i, cfg.head(i), &set, rng)?;
                let version = d.heads_done.len() as u32;
                tracing::info!(task = %req.task, ?st, version, "distilled");
                if let Some(root) = state_dir.as_deref() {
                    // Kept before the answer: a distiller that dies now comes back with this task.
                    k.save(root)?;
                }
                let d = &k.d;
                let bytes = d.offline.to_safetensors()?;
                let m = WeightsMeta { tasks: cfg.tasks.clone(), version, trained: None }.to_metadata();
                let sent = futures::executor::block_on(offline_tx.send(KIND_WEIGHTS, &m, bytes))?;
                info.publish(PolicyInfo {
                    header: crl_msgs::std_msgs::msg::Header { stamp: clock.now(), frame_id: String::new() },
                    transfer_id: sent.transfer_id,
                    sha256: sent.sha256,
                    tasks: cfg.tasks.clone(),
                    version,
                })?;
                stats.lock().unwrap_or_else(|e| e.into_inner()).distilled += 1;
                Ok(version)
            })();
            match r {
                Ok(v) => Distill_Response { ok: true, message: String::new(), policy_version: v },
                Err(e) => {
                    tracing::warn!(error = %format!("{e:#}"), "distill failed");
                    Distill_Response { ok: false, message: format!("{e:#}"), policy_version: 0 }
                }
            }
        });
    });
    let st = stats.lock().unwrap_or_else(|e| e.into_inner()).clone();
    Ok(st)
}

/// The distiller's state: the offline actor with its expert buffer and
/// Adam, and the node's RNG stream; `after_<k>/` in `state_dir` after k tasks.
struct Kept {
    d: Distiller,
    rng: rand_chacha::ChaCha8Rng,
}

/// What `distiller_node.json` holds beside the distiller's state.
#[derive(serde::Serialize, serde::Deserialize)]
struct NodeState {
    completed: usize,
    rng: rl::RngState,
}

impl Kept {
    fn fresh(cfg: &SequenceConfig) -> Result<Self> {
        Ok(Self {
            d: Distiller::for_sequence(cfg, metaworld::OBS_DIM, metaworld::ACT_DIM)?,
            rng: rand_chacha::ChaCha8Rng::seed_from_u64(continual::seeds::stream(
                cfg.seed,
                continual::seeds::DISTILLER_NODE_STREAM,
            )),
        })
    }

    const MARKER: &'static str = "distiller_node.json";

    fn after(root: &std::path::Path, k: usize) -> std::path::PathBuf {
        continual::checkpoint::after_dir(root, k)
    }

    /// The largest k with a whole `after_<k>/`.
    fn newest(root: &std::path::Path) -> Option<usize> {
        continual::checkpoint::newest_after(root, Self::MARKER)
    }

    /// The state after `k` tasks: fresh for k = 0, else what [`Kept::save`] kept.
    fn load(cfg: &SequenceConfig, root: Option<&std::path::Path>, k: usize) -> Result<Self> {
        let mut s = Self::fresh(cfg)?;
        if k == 0 {
            return Ok(s);
        }
        let root = root.context("no state_dir: the state before this task was not kept")?;
        let ns: NodeState = continual::checkpoint::read_after(root, k, Self::MARKER, |n: &NodeState| n.completed)?;
        continual::checkpoint::load_distiller_state(&mut s.d, &Self::after(root, k), k)?;
        s.rng = ns.rng.restore()?;
        Ok(s)
    }

    /// Writes the state after its tasks; keeps that and the one before.
    fn save(&self, root: &std::path::Path) -> Result<()> {
        std::fs::create_dir_all(root).with_context(|| format!("parameter state_dir: {}", root.display()))?;
        let k = self.d.heads_done.len();
        let dir = Self::after(root, k);
        let tmp = continual::checkpoint::partial(&dir)?;
        continual::checkpoint::save_distiller_state(&self.d, &tmp)?;
        let ns = NodeState { completed: k, rng: rl::RngState::capture(&self.rng) };
        continual::store::write_atomic(&tmp.join(Self::MARKER), serde_json::to_string(&ns)?.as_bytes())?;
        continual::checkpoint::swap_in(&tmp, &dir)?;
        continual::checkpoint::prune_after(root, k);
        Ok(())
    }
}
