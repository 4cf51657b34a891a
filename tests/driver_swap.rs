//! The driver contract's promise (DESIGN.md): a driver written in another
//! language replaces sim_node with no change to the other nodes. One Rust
//! policy_node (`policy:=scripted`, Meta-World's scripted experts) drives
//! (a) the Rust sim_node, then, without a restart, (b) the Python Meta-World
//! 3.1.1 driver `tests/python/mw_driver.py` on the same tasks and goals
//! (MT1(task, 0) train task 0). This test is only the orchestrator any other
//! node would be: `sim/switch_task`, `policy/engage`, `sim/reset`, then it
//! watches `sim/observation` until the episode is truncated.
//!
//! Checks: every episode runs in lockstep (steps 0..=500, each once, in
//! order), both drivers start from the same goal, success (any step) is the
//! same on both drivers, and the expert succeeds against Python's own
//! Meta-World. The first-success steps are printed (`--nocapture`).
//!
//! Domain 152; nodes here take it from `ROS_DOMAIN_ID`, set once before any
//! node starts.

use anyhow::{ensure, Context, Result};
use crl_msgs::crl_msgs::msg::Observation;
use crl_msgs::crl_msgs::srv::{
    Engage_Request, Engage_Response, Reset_Request, Reset_Response, SwitchTask_Request, SwitchTask_Response,
};
use crl_tests::{floats, json_lines, max_abs_diff, run_python, Reap, Stop};
use futures::executor::block_on;
use std::time::{Duration, Instant};
use transport::node::with_timeout;
use transport::runtime::Shutdown;
use transport::{names, qos, Client, Node, RosArgs, Subscription};

const DOMAIN: u16 = 152;
const TASKS: [&str; 3] = ["reach", "push", "button-press"];
/// MT1 train goals per task.
const GOALS: usize = 2;
const MAX_STEPS: u32 = 500;

/// The orchestrator: what a coordinator would hold.
struct Orchestrator {
    node: Node,
    switch: Client<SwitchTask_Request, SwitchTask_Response>,
    reset: Client<Reset_Request, Reset_Response>,
    engage: Client<Engage_Request, Engage_Response>,
    obs: Subscription<Observation>,
}

#[derive(Debug, Clone)]
struct Episode {
    task: String,
    first_obs: Vec<f64>,
    first_success: Option<u32>,
    final_reward: f64,
}

const CALL: Duration = Duration::from_secs(10);

impl Orchestrator {
    fn new() -> Result<Self> {
        let mut node = Node::new("swap_test", &RosArgs::default(), None)?;
        let switch = node.client(names::SIM_SWITCH_TASK)?;
        let reset = node.client(names::SIM_RESET)?;
        let engage = node.client(names::POLICY_ENGAGE)?;
        let obs = node.subscription(names::SIM_OBSERVATION, qos::control())?;
        Ok(Self { node, switch, reset, engage, obs })
    }

    /// Engages the policy node as the driver of whatever driver is up.
    fn engage_policy(&self) -> Result<()> {
        crl_tests::engage_policy(&self.node, &self.engage)
    }

    fn episode(&self, task: &str, goal: &[f64]) -> Result<Episode> {
        // Switching is idempotent: sent again if no answer comes (as the
        // coordinator does; once seen to time out on a loaded machine).
        let req = SwitchTask_Request { task: task.into(), goal: goal.to_vec(), reset_networks: false };
        let r = self.switch.call_idempotent(req, CALL, 3)?;
        ensure!(r.ok, "switch_task {task}: {}", r.message);
        while self.obs.try_recv()?.is_some() {}
        let r = block_on(self.reset.call(Reset_Request { seed: 0 }, CALL))?;
        ensure!(r.ok, "reset: {}", r.message);
        let o0 = r.observation;
        ensure!(o0.task == task && o0.step == 0 && o0.observation.len() == 39, "reset observation {o0:?}");
        let mut next = 0u32;
        let mut first_success = None;
        loop {
            let (o, _) = block_on(with_timeout(Duration::from_secs(10), self.obs.recv()))
                .with_context(|| format!("{task}: no observation after step {next} for 10 s"))??;
            if o.episode != o0.episode {
                continue; // an earlier episode's, still in flight
            }
            ensure!(
                o.step == next,
                "{task}: observation step {} where step {} was due (lockstep: each step once, in order)",
                o.step,
                next
            );
            if o.step == 0 {
                ensure!(o.observation == o0.observation, "{task}: published reset observation differs from the reply");
            }
            if o.success && first_success.is_none() {
                first_success = Some(o.step);
            }
            if o.truncated {
                ensure!(o.step == MAX_STEPS, "{task}: truncated at step {}", o.step);
                return Ok(Episode {
                    task: task.into(),
                    first_obs: o0.observation,
                    first_success,
                    final_reward: o.reward,
                });
            }
            ensure!(o.step < MAX_STEPS, "{task}: step {} without truncation", o.step);
            next += 1;
        }
    }

    fn run_all(&self, cases: &[(&str, Vec<f64>)]) -> Result<Vec<Episode>> {
        block_on(self.switch.wait_for_service(&self.node, CALL))?;
        block_on(self.reset.wait_for_service(&self.node, CALL))?;
        self.engage_policy()?;
        // Let the policy's sim/observation and sim/action match the driver too.
        std::thread::sleep(Duration::from_millis(500));
        cases.iter().map(|(task, goal)| self.episode(task, goal)).collect()
    }
}

/// MT1(task, 0)'s first `GOALS` train goals, each with the first-success step
/// of Python's own scripted expert on it in Python Meta-World, in-process (no DDS).
fn mw_goals(task: &str) -> Result<Vec<(Vec<f64>, Option<u64>)>> {
    let out = run_python("mw_oracle.py", &["scripted", task, "--seed", "0", "--n", &GOALS.to_string()])?;
    let v: serde_json::Value = serde_json::from_str(out.trim())?;
    let eps = v["episodes"].as_array().context("episodes")?;
    ensure!(eps.len() == GOALS, "mw_oracle: {v}");
    Ok(eps.iter().map(|e| (floats(&e["rand_vec"]), e["first_success"].as_u64())).collect())
}

fn step(s: Option<impl std::fmt::Display>) -> String {
    s.map_or_else(|| "none".into(), |s| s.to_string())
}

fn spawn_mw_driver(task: &str, goal: &[f64]) -> Result<(Reap, std::io::BufReader<std::process::ChildStdout>)> {
    let (goal, domain) = (serde_json::to_string(goal)?, DOMAIN.to_string());
    let args = ["--domain", &domain, "--task", task, "--goal", &goal, "--timeout", "80"];
    let (child, out, _) = crl_tests::spawn_peer("mw_driver.py", &args)?;
    // Its endpoints exist now; give discovery (loopback, well under 1 s) time
    // to match them with ours, so no service reply goes to an unmatched reader.
    std::thread::sleep(Duration::from_secs(1));
    Ok((child, out))
}

#[test]
fn policy_node_drives_sim_node_and_the_python_driver_alike() -> Result<()> {
    std::env::set_var("ROS_DOMAIN_ID", DOMAIN.to_string());
    let t0 = Instant::now();
    let mut oracle: Vec<(Vec<f64>, Option<u64>)> = Vec::new();
    let mut cases: Vec<(&str, Vec<f64>)> = Vec::new();
    for task in TASKS {
        for (goal, first) in mw_goals(task)? {
            cases.push((task, goal.clone()));
            oracle.push((goal, first));
        }
    }

    let policy_shutdown = Shutdown::new();
    let policy_stop = Stop(policy_shutdown.clone());
    let policy_args = RosArgs::parse(["--ros-args", "-p", "policy:=scripted"])?;
    let policy = std::thread::spawn(move || policy_node::run(&policy_args, &policy_shutdown));
    let orch = Orchestrator::new()?;

    // (a) Rust sim_node.
    let sim_shutdown = Shutdown::new();
    let sim_stop = Stop(sim_shutdown.clone());
    let sim_args = RosArgs::parse(["--ros-args", "-p", "task:=reach"])?;
    let sim = std::thread::spawn(move || sim_node::run(&sim_args, &sim_shutdown));
    let rust = orch.run_all(&cases);
    drop(sim_stop);
    let sim_stats = sim.join().map_err(|_| anyhow::anyhow!("sim_node panicked"))??;
    let rust = rust.context("driving sim_node")?;
    let t_rust = t0.elapsed();

    // (b) The Python Meta-World driver, same policy node, same orchestrator.
    let (mut driver, mut out) = spawn_mw_driver(cases[0].0, &cases[0].1)?;
    let python = orch.run_all(&cases);
    drop(driver.0.stdin.take());
    let status = driver.0.wait()?;
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut out, &mut rest)?;
    drop(policy_stop);
    let policy_stats = policy.join().map_err(|_| anyhow::anyhow!("policy_node panicked"))??;
    let python = python.context("driving mw_driver.py")?;
    ensure!(status.success(), "mw_driver.py exited with {status}");
    let py_stats = json_lines(&rest)?.last().context("mw_driver printed no counters")?["stats"].clone();
    let t_all = t0.elapsed();

    eprintln!("first success step (success any step of 500) per task and MT1 goal:");
    eprintln!("task          target xy gap  reset gap  sim_node  mw_driver  Python alone  final reward sim/mw");
    for (((task, _), (_, py_alone)), (r, p)) in cases.iter().zip(&oracle).zip(rust.iter().zip(&python)) {
        assert_eq!((&r.task, &p.task), (&task.to_string(), &task.to_string()));
        // obs[36..39] is the target; its z may come from where the object settled.
        let (goal_gap, _) = max_abs_diff(&r.first_obs[36..38], &p.first_obs[36..38]);
        let (reset_gap, _) = max_abs_diff(&r.first_obs, &p.first_obs);
        eprintln!(
            "{task:<13} {goal_gap:>13.2e}  {reset_gap:>9.2e}  {:>8}  {:>9}  {:>12}  {:.2} / {:.2}",
            step(r.first_success),
            step(p.first_success),
            step(*py_alone),
            r.final_reward,
            p.final_reward
        );
        // The Python driver over DDS with the Rust port of the expert: the same
        // closed loop as Python Meta-World with its own expert, in-process.
        assert_eq!(p.first_success.map(u64::from), *py_alone, "{task}: mw_driver + policy_node vs Python alone");
        // Same goal on both drivers: the target's x, y agree.
        assert!(goal_gap < 1e-9, "{task}: target x, y differ by {goal_gap:e}");
        // The reset state differs only by settling physics (tests/env_parity.rs bounds it).
        assert!(reset_gap < 0.02, "{task}: reset observations differ by {reset_gap}");
    }
    eprintln!("sim_node {sim_stats:?}\nmw_driver {py_stats}\npolicy_node {policy_stats:?}");
    eprintln!("timings: sim_node part {:.1} s, total {:.1} s", t_rust.as_secs_f64(), t_all.as_secs_f64());
    for (r, p) in rust.iter().zip(&python) {
        assert!(p.first_success.is_some(), "{}: the scripted expert did not succeed against Python Meta-World", p.task);
        assert_eq!(r.first_success.is_some(), p.first_success.is_some(), "{}: success differs between drivers", r.task);
    }

    let n = cases.len() as u64;
    let steps = n * u64::from(MAX_STEPS);
    // Repeats (a late answer on a loaded machine makes the policy node send a
    // step again; the driver answers it again) are allowed, drops are not.
    assert_eq!(
        sim_node::SimStats {
            actions: transport::driver::Unstepped { repeats: 0, ..sim_stats.actions.clone() },
            ..sim_stats.clone()
        },
        sim_node::SimStats { steps, resets: n, switches: n, ..Default::default() },
        "sim_node dropped nothing"
    );
    let mut py = py_stats.clone();
    py.as_object_mut().context("mw_driver counters")?.remove("repeats");
    assert_eq!(
        py,
        serde_json::json!({"steps": steps, "resets": n, "stale": 0, "not_engaged": 0, "invalid": 0, "after_end": 0, "switches": n}),
        "mw_driver dropped nothing"
    );
    assert_eq!(policy_stats.actions_published, 2 * steps, "one action per live observation");
    assert_eq!(policy_stats.observations_ignored, 0);
    Ok(())
}
