//! The real-arm adapter (`nodes/arm_node`) end to end: the policy node
//! (Meta-World's scripted reach expert, unchanged) drives a fake arm
//! (`tests/python/fake_arm.py`: Python Cyclone DDS, kinematic, MoveIt Servo's
//! twist input, /tf with a static link, /joint_states, a GripperCommand action
//! server) through the adapter, over the same driver contract as sim_node.
//!
//! Checks: a reset brings the end effector home and opens the gripper; the
//! closed loop reaches the goal (the hand's position comes back from /tf, so
//! this is the arm moving, not a model); every step is answered once, in
//! order, with Meta-World's observation layout (the previous frame, the
//! goal); no commanded speed exceeds `max_speed`; a goal outside the
//! workspace box leaves the arm at the box's edge; bad task switches are
//! refused; the gripper got GripperCommand goals (open at reset, the expert's
//! half-open for reach). Domain 226.

use anyhow::{ensure, Context, Result};
use crl_msgs::crl_msgs::msg::Observation;
use crl_msgs::crl_msgs::srv::{
    Engage_Request, Engage_Response, Reset_Request, Reset_Response, SwitchTask_Request, SwitchTask_Response,
};
use crl_tests::{floats, json_lines, Reap, Stop};
use futures::executor::block_on;
use std::time::Duration;
use transport::node::with_timeout;
use transport::runtime::Shutdown;
use transport::{names, qos, Client, Node, RosArgs, Subscription};

const DOMAIN: u16 = 226;
const CALL: Duration = Duration::from_secs(10);
const MAX_SPEED: f64 = 0.25;
const WORKSPACE_MAX_Y: f64 = 1.025;
const HOME: [f64; 3] = [0.0, 0.6, 0.2];

struct Orchestrator {
    node: Node,
    switch: Client<SwitchTask_Request, SwitchTask_Response>,
    reset: Client<Reset_Request, Reset_Response>,
    engage: Client<Engage_Request, Engage_Response>,
    obs: Subscription<Observation>,
}

fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt()
}

impl Orchestrator {
    fn new() -> Result<Self> {
        let mut node = Node::new("arm_test", &RosArgs::default(), None)?;
        let switch = node.client(names::SIM_SWITCH_TASK)?;
        let reset = node.client(names::SIM_RESET)?;
        let engage = node.client(names::POLICY_ENGAGE)?;
        let obs = node.subscription(names::SIM_OBSERVATION, qos::control())?;
        Ok(Self { node, switch, reset, engage, obs })
    }

    fn switch(&self, task: &str, goal: &[f64]) -> Result<SwitchTask_Response> {
        let req = SwitchTask_Request { task: task.into(), goal: goal.to_vec(), reset_networks: false };
        self.switch.call_idempotent(req, CALL, 3).map_err(Into::into)
    }

    /// Engages the policy node as the driver of whatever driver is up.
    fn engage_policy(&self) -> Result<()> {
        crl_tests::engage_policy(&self.node, &self.engage)
    }

    /// One episode toward `goal`: returns every observation until `done` says
    /// stop (or `max` steps).
    fn episode(&self, goal: &[f64], max: u32, done: impl Fn(&Observation) -> bool) -> Result<Vec<Observation>> {
        let r = self.switch("reach", goal)?;
        ensure!(r.ok, "switch_task: {}", r.message);
        while self.obs.try_recv()?.is_some() {}
        let r = block_on(self.reset.call(Reset_Request { seed: 0 }, Duration::from_secs(20)))?;
        ensure!(r.ok, "reset: {}", r.message);
        let o0 = r.observation;
        ensure!(o0.step == 0 && o0.observation.len() == 39, "reset observation {o0:?}");
        let mut seen = vec![o0.clone()];
        let mut next = 1u32;
        while next <= max {
            let (o, _) = block_on(with_timeout(Duration::from_secs(10), self.obs.recv()))
                .with_context(|| format!("no observation for step {next} within 10 s"))??;
            if o.episode != o0.episode || o.step == 0 {
                continue;
            }
            ensure!(o.step == next, "observation step {} where {next} was due (lockstep)", o.step);
            let prev = &seen.last().context("none")?.observation;
            ensure!(o.observation[18..36] == prev[..18], "step {next}: obs[18..36] is not the previous frame");
            ensure!(o.observation[36..39] == *goal, "step {next}: the goal in the observation");
            seen.push(o);
            next += 1;
            if done(seen.last().context("none")?) {
                break;
            }
        }
        Ok(seen)
    }
}

fn spawn_fake_arm() -> Result<(Reap, std::io::BufReader<std::process::ChildStdout>)> {
    let domain = DOMAIN.to_string();
    let args = ["--domain", &domain, "--start", "0.1", "0.5", "0.25", "--timeout", "150"];
    let (child, out, _) = crl_tests::spawn_peer("fake_arm.py", &args)?;
    Ok((child, out))
}

#[test]
fn policy_node_drives_a_fake_arm_through_the_adapter() -> Result<()> {
    std::env::set_var("ROS_DOMAIN_ID", DOMAIN.to_string());
    let (mut arm, mut arm_out) = spawn_fake_arm()?;
    let adapter_shutdown = Shutdown::new();
    let adapter_stop = Stop(adapter_shutdown.clone());
    let adapter_args = RosArgs::parse([
        "--ros-args",
        "-p",
        "step_secs:=0.05",
        "-p",
        &format!("max_speed:={MAX_SPEED}"),
        "-p",
        "finger_joints:=[finger_left, finger_right]",
    ])?;
    let adapter = std::thread::spawn(move || arm_node::run(&adapter_args, &adapter_shutdown));
    let policy_shutdown = Shutdown::new();
    let policy_stop = Stop(policy_shutdown.clone());
    let policy_args = RosArgs::parse(["--ros-args", "-p", "policy:=scripted"])?;
    let policy = std::thread::spawn(move || policy_node::run(&policy_args, &policy_shutdown));
    let orch = Orchestrator::new()?;
    block_on(orch.switch.wait_for_service(&orch.node, CALL))?;
    block_on(orch.reset.wait_for_service(&orch.node, CALL))?;

    // Bad switches are refused, with the reason.
    let r = orch.switch("spoon", &[])?;
    ensure!(!r.ok && r.known_tasks.len() == 50, "unknown task: {r:?}");
    let r = orch.switch("reach", &[0.1, 0.2])?;
    ensure!(!r.ok && r.message.contains("3-d target"), "a 2-value goal: {r:?}");
    let r = orch.switch("reach", &[0.1, f64::NAN, 0.2])?;
    ensure!(!r.ok, "a NaN goal: {r:?}");

    orch.engage_policy()?;
    std::thread::sleep(Duration::from_millis(500));

    // (1) Reach a goal inside the workspace.
    let goal = [-0.1, 0.8, 0.15];
    let reach = orch.episode(&goal, 150, |o| dist(&o.observation[..3], &goal) < 0.01)?;
    let o0 = &reach[0].observation;
    let home_err = dist(&o0[..3], &HOME);
    ensure!(home_err < 0.01, "reset left the hand {home_err} m from home: {:?}", &o0[..3]);
    let last = reach.last().context("no steps")?;
    let miss = dist(&last.observation[..3], &goal);
    eprintln!(
        "reach: {} steps, {:.4} m from the goal at the end (start {:.3} m); gripper obs at reset {:.3}, at the end {:.3}",
        reach.len() - 1,
        miss,
        dist(&o0[..3], &goal),
        o0[3],
        last.observation[3]
    );
    ensure!(miss < 0.01, "the closed loop did not reach the goal: {miss} m left after {} steps", reach.len() - 1);
    // The gripper: open (0.08 m = 0.8 of Meta-World's 0.1 m scale) at reset,
    // half open (the reach expert's 0 effort) once the goal has been carried out.
    ensure!((o0[3] - 0.8).abs() < 0.05, "gripper at reset: {}", o0[3]);
    ensure!((last.observation[3] - 0.4).abs() < 0.05, "gripper after the expert's half-open: {}", last.observation[3]);

    // (2) A goal beyond the workspace (y > 1.025): the arm stops at the edge.
    let beyond = [0.0, 1.2, 0.2];
    let edge = orch.episode(&beyond, 70, |_| false)?;
    let y = edge.last().context("no steps")?.observation[1];
    eprintln!("beyond the box: hand y {y:.4} after {} steps (box edge {WORKSPACE_MAX_Y})", edge.len() - 1);
    ensure!(y <= WORKSPACE_MAX_Y + 1e-3 && y > WORKSPACE_MAX_Y - 0.02, "hand y {y} at the box edge {WORKSPACE_MAX_Y}");

    // Stop everything; the fake arm reports what it was commanded.
    let _ = block_on(orch.engage.call(Engage_Request { driver: String::new(), engage: false }, CALL));
    drop(policy_stop);
    let policy_stats = policy.join().map_err(|_| anyhow::anyhow!("policy_node panicked"))??;
    drop(adapter_stop);
    let stats = adapter.join().map_err(|_| anyhow::anyhow!("arm_node panicked"))??;
    drop(arm.0.stdin.take());
    let status = arm.0.wait()?;
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut arm_out, &mut rest)?;
    ensure!(status.success(), "fake_arm.py exited with {status}");
    let fake = json_lines(&rest)?.last().cloned().context("fake_arm printed nothing")?;
    eprintln!("arm_node {stats:?}\npolicy_node {policy_stats:?}\nfake arm {fake}");
    let max_speed = fake["max_speed"].as_f64().context("max_speed")?;
    ensure!(max_speed <= MAX_SPEED + 1e-9, "the arm was commanded {max_speed} m/s (max_speed {MAX_SPEED})");
    ensure!(floats(&fake["hi"])[1] <= WORKSPACE_MAX_Y + 1e-3, "the arm left the workspace: {fake}");
    let goals = floats(&fake["goals"]);
    ensure!(goals.contains(&0.08) && goals.contains(&0.04), "gripper goals {goals:?}");
    ensure!(stats.resets == 2 && stats.failed_resets == 0, "{stats:?}");
    ensure!(stats.steps >= (reach.len() + edge.len() - 2) as u64, "{stats:?}");
    // (The policy's resends of a step whose observation was late are dropped
    // as stale, an action in flight at the release as not engaged: neither moves the arm.)
    ensure!(stats.actions.invalid == 0 && stats.inactive == 0, "{stats:?}");
    ensure!(stats.limited > 0, "the box edge must have limited some steps: {stats:?}");
    Ok(())
}
