//! The simulator as a driver: Meta-World (crates/metaworld) behind the driver
//! contract every other node talks to. A real arm driver replaces this node
//! by keeping the same contract:
//!
//! - publishes `sim/observation` (crl_msgs/Observation) after every reset and
//!   accepted step, `/joint_states` (sensor_msgs/JointState, sensor QoS) and
//!   `sim/ee_pose` (geometry_msgs/PoseStamped);
//! - subscribes `sim/action` (crl_msgs/Action) and steps once per action that
//!   comes from the engaged driver and answers the current (episode, step);
//!   stale or duplicate actions, actions from other nodes, wrong lengths and
//!   non-finite values are dropped and counted;
//! - serves `sim/switch_task` (unknown task -> ok=false with the known
//!   tasks), `sim/reset` (starts an episode, returns and publishes its first
//!   observation) and `sim/engage` (chooses the one driver explicitly).
//!
//! Parameters: `task` (initial task, default `reach`), `seed` (goal seed, 0: a task's goal
//! without an explicit one is its first train task in Meta-World's MT50(seed), the paper's).

use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{Context, Result};
use crl_msgs::crl_msgs::msg::{Action, Observation};
use crl_msgs::crl_msgs::srv::{
    Engage_Request, Engage_Response, Reset_Request, Reset_Response, SwitchTask_Request, SwitchTask_Response,
};
use crl_msgs::geometry_msgs::msg::{Point, Pose, PoseStamped, Quaternion};
use crl_msgs::sensor_msgs::msg::JointState;
use transport::runtime::{stamp, Shutdown};
use transport::{names, qos, Node, RosArgs};

/// Counters of what the node accepted and dropped.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SimStats {
    /// Actions that stepped the simulator.
    pub steps: u64,
    /// Episodes started.
    pub resets: u64,
    /// Actions for another (episode, step) than the current one.
    pub stale: u64,
    /// Actions from a node that is not the engaged driver.
    pub not_engaged: u64,
    /// Actions of the wrong length or with NaN/inf.
    pub invalid: u64,
    /// Actions after the episode ended (before the next reset).
    pub after_end: u64,
    /// Samples on sim/action that did not decode.
    pub malformed: u64,
    /// Task switches.
    pub switches: u64,
}

const ARM_JOINTS: [&str; 9] =
    ["right_j0", "right_j1", "right_j2", "right_j3", "right_j4", "right_j5", "right_j6", "r_close", "l_close"];

struct Sim {
    env: metaworld::SawyerEnv,
    seed: u64,
    goal: Vec<f64>,
    episode: u32,
    step: u32,
    /// The episode is running (reset done, not truncated).
    live: bool,
    driver: String,
    last: Option<Observation>,
    stats: SimStats,
    joints: Vec<(String, usize)>,
}

impl Sim {
    fn make(task: &str, goal: &[f64], seed: u64) -> Result<(metaworld::SawyerEnv, Vec<f64>)> {
        let mut env = metaworld::make(task)?;
        let goal = if goal.is_empty() {
            metaworld::goals::set_mt50_goal(&mut env, seed)?
        } else {
            env.set_goal(goal)?;
            goal.to_vec()
        };
        Ok((env, goal))
    }

    fn joint_ids(env: &metaworld::SawyerEnv) -> Vec<(String, usize)> {
        let m = env.core().sim.model();
        ARM_JOINTS.iter().filter_map(|n| m.joint_id(n).ok().map(|j| (n.to_string(), m.jnt_qpos_adr(j)))).collect()
    }

    fn observation(&self, obs: &[f64], reward: f64, success: bool, truncated: bool) -> Observation {
        Observation {
            header: crl_msgs::std_msgs::msg::Header { stamp: stamp(), frame_id: "world".into() },
            task: self.env.name().to_string(),
            episode: self.episode,
            step: self.step,
            observation: obs.to_vec(),
            reward,
            success,
            truncated,
            terminated: false,
        }
    }

    fn joint_state(&self) -> JointState {
        let qpos = self.env.core().sim.qpos();
        JointState {
            header: crl_msgs::std_msgs::msg::Header { stamp: stamp(), frame_id: "world".into() },
            name: self.joints.iter().map(|(n, _)| n.clone()).collect(),
            position: self.joints.iter().map(|(_, a)| qpos[*a]).collect(),
            velocity: Vec::new(),
            effort: Vec::new(),
        }
    }

    fn ee_pose(&self) -> PoseStamped {
        let p = self.env.core().hand_pos();
        PoseStamped {
            header: crl_msgs::std_msgs::msg::Header { stamp: stamp(), frame_id: "world".into() },
            pose: Pose {
                position: Point { x: p[0], y: p[1], z: p[2] },
                orientation: Quaternion { x: 0.0, y: 1.0, z: 0.0, w: 0.0 },
            },
        }
    }
}

struct Pubs {
    obs: transport::Publisher<Observation>,
    joints: transport::Publisher<JointState>,
    pose: transport::Publisher<PoseStamped>,
}

impl Pubs {
    fn publish(&self, sim: &Sim, o: &Observation) {
        for r in [self.obs.publish(o.clone()), self.joints.publish(sim.joint_state()), self.pose.publish(sim.ee_pose())]
        {
            if let Err(e) = r {
                tracing::warn!(error = %e, "publish failed");
            }
        }
    }
}

/// The node's parameters (anything else is refused at start; `crl` checks a
/// launch file's `nodes` section against them before starting anything).
pub const PARAMS: &[&str] = &["task", "seed", transport::node::SERVICE_MAPPING_PARAM];

/// Runs the node until `shutdown`; returns its counters.
pub fn run(args: &RosArgs, shutdown: &Shutdown) -> Result<SimStats> {
    let mut node = Node::new("sim", args, None)?;
    let p = node.params().clone();
    p.check_known(PARAMS)?;
    let task = p.string("task", "reach")?;
    let seed = p.u64("seed", 0)?;
    let (env, goal) = Sim::make(&task, &[], seed).with_context(|| format!("parameter task: {task}"))?;
    let joints = Sim::joint_ids(&env);
    let sim = Arc::new(Mutex::new(Sim {
        env,
        seed,
        goal,
        episode: 0,
        step: 0,
        live: false,
        driver: String::new(),
        last: None,
        stats: SimStats::default(),
        joints,
    }));
    let pubs = Arc::new(Pubs {
        obs: node.publisher(names::SIM_OBSERVATION, qos::control())?,
        joints: node.publisher(names::JOINT_STATES, qos::sensor_data())?,
        pose: node.publisher(names::SIM_EE_POSE, qos::sensor_data())?,
    });
    let actions = node.subscription::<Action>(names::SIM_ACTION, qos::control())?;
    let switch = node.server::<SwitchTask_Request, SwitchTask_Response>(names::SIM_SWITCH_TASK)?;
    let reset = node.server::<Reset_Request, Reset_Response>(names::SIM_RESET)?;
    let engage = node.server::<Engage_Request, Engage_Response>(names::SIM_ENGAGE)?;
    tracing::info!(task = %task, "sim ready");

    std::thread::scope(|s| -> Result<()> {
        let (sim1, sd) = (sim.clone(), shutdown.clone());
        s.spawn(move || {
            transport::runtime::serve_until(&switch, &sd, |req| {
                let mut g = sim1.lock().unwrap_or_else(|e| e.into_inner());
                switch_task(&mut g, req)
            })
        });
        let (sim2, sd, pubs2) = (sim.clone(), shutdown.clone(), pubs.clone());
        s.spawn(move || {
            transport::runtime::serve_until(&reset, &sd, |_req| {
                let mut g = sim2.lock().unwrap_or_else(|e| e.into_inner());
                match g.env.reset() {
                    Ok(obs) => {
                        g.episode += 1;
                        g.step = 0;
                        g.live = true;
                        g.stats.resets += 1;
                        let o = g.observation(&obs, 0.0, false, false);
                        g.last = Some(o.clone());
                        pubs2.publish(&g, &o);
                        Reset_Response { ok: true, message: String::new(), observation: o }
                    }
                    Err(e) => Reset_Response {
                        ok: false,
                        message: format!("reset failed: {e}"),
                        observation: Default::default(),
                    },
                }
            })
        });
        let (sim3, sd) = (sim.clone(), shutdown.clone());
        s.spawn(move || {
            transport::runtime::serve_until(&engage, &sd, |req| {
                let mut g = sim3.lock().unwrap_or_else(|e| e.into_inner());
                if req.engage {
                    if req.driver.is_empty() {
                        return Engage_Response {
                            ok: false,
                            message: "engage: driver name is empty".into(),
                            driver: g.driver.clone(),
                        };
                    }
                    if req.driver != g.driver {
                        tracing::info!(from = %g.driver, to = %req.driver, "driver engaged");
                    }
                    g.driver = req.driver;
                } else if req.driver.is_empty() || req.driver == g.driver {
                    g.driver.clear();
                }
                Engage_Response { ok: true, message: String::new(), driver: g.driver.clone() }
            })
        });
        // The action loop: lockstep stepping (one timer for the idle wake-ups, not one per action).
        let mut ticker = transport::Ticker::new(Duration::from_millis(200));
        while !shutdown.is_set() {
            let Some(r) = ticker.block_race(actions.recv()) else {
                continue;
            };
            let (a, _) = match r {
                Ok(v) => v,
                Err(e) => {
                    tracing::warn!(error = %e, "sim/action");
                    continue;
                }
            };
            let mut g = sim.lock().unwrap_or_else(|e| e.into_inner());
            g.stats.malformed = actions.malformed();
            if a.source != g.driver || g.driver.is_empty() {
                g.stats.not_engaged += 1;
                continue;
            }
            if a.episode != g.episode || a.step != g.step {
                g.stats.stale += 1;
                continue;
            }
            if !g.live {
                g.stats.after_end += 1;
                continue;
            }
            if a.action.len() != metaworld::ACT_DIM || a.action.iter().any(|v| !v.is_finite()) {
                g.stats.invalid += 1;
                tracing::warn!(len = a.action.len(), "invalid action dropped");
                continue;
            }
            match g.env.step(&a.action) {
                Ok(st) => {
                    g.step += 1;
                    g.stats.steps += 1;
                    if st.truncated {
                        g.live = false;
                    }
                    let o = g.observation(&st.obs, st.reward, st.info.success, st.truncated);
                    g.last = Some(o.clone());
                    pubs.publish(&g, &o);
                }
                Err(e) => {
                    g.stats.invalid += 1;
                    tracing::warn!(error = %e, "step refused");
                }
            }
        }
        Ok(())
    })?;
    let mut st = sim.lock().unwrap_or_else(|e| e.into_inner()).stats.clone();
    st.malformed = actions.malformed();
    Ok(st)
}

fn switch_task(g: &mut Sim, req: SwitchTask_Request) -> SwitchTask_Response {
    let known: Vec<String> = metaworld::task_names().into_iter().map(String::from).collect();
    if !known.contains(&req.task) {
        return SwitchTask_Response { ok: false, message: format!("unknown task {:?}", req.task), known_tasks: known };
    }
    match Sim::make(&req.task, &req.goal, g.seed) {
        Ok((env, goal)) => {
            g.joints = Sim::joint_ids(&env);
            g.env = env;
            g.goal = goal;
            g.live = false;
            g.stats.switches += 1;
            tracing::info!(task = %req.task, goal = ?g.goal, "switched task");
            SwitchTask_Response { ok: true, message: format!("goal {:?}", g.goal), known_tasks: Vec::new() }
        }
        Err(e) => SwitchTask_Response { ok: false, message: format!("{e:#}"), known_tasks: known },
    }
}
