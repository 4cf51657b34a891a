//! Parity of the Rust Meta-World with Python Meta-World 3.1.1 (MuJoCo 3.3.0).
//!
//! MuJoCo 2.2.2 (ours) and 3.3.0 (Python's) integrate slightly differently, so two
//! kinds of comparison keep code differences apart from physics differences:
//!
//! 1. State injection (tight). For every step of a Python trajectory we load
//!    Python's simulator state (qpos, qvel, mocap, solver warm start, and the
//!    values Meta-World fixes at reset) into our env, run `mj_forward`, and compute
//!    the observation and reward. Forward kinematics is the same computation in
//!    both MuJoCo versions, so any difference above float rounding is a bug in
//!    our task code. Tolerance 1e-9 on every observation value and on the reward
//!    (rounding is ~1e-15; rewards divide by margins of ~0.01, amplifying it
//!    to ~1e-12 at most).
//!
//! 2. Whole trajectories (loose). The physics difference shows up from the first
//!    step (the hand-settling reset already differs by ~2 mm), and contacts make
//!    open-loop replays diverge chaotically, so: (a) under Python's random actions
//!    replayed open loop the hand stays within `HAND_GAP_M` of Python's; (b) our
//!    scripted policy, closed loop, succeeds on the same goals as Python's and at
//!    nearly the same step.

use crl_tests::{floats, json_lines, max_abs_diff, run_python};
use metaworld::EnvState;
use std::collections::BTreeMap;

fn goals(task: &str, n: usize) -> Vec<Vec<f64>> {
    let text = run_python("mw_oracle.py", &["goals", task, "--n", &n.to_string()]).expect("oracle goals");
    serde_json::from_str(&text).expect("goals json")
}

fn python_rollout(task: &str, goal: &[f64], policy: &str, steps: usize) -> Vec<serde_json::Value> {
    let goal = serde_json::to_string(goal).expect("json");
    let text = run_python(
        "mw_oracle.py",
        &["rollout", task, "--rand-vec", &goal, "--policy", policy, "--steps", &steps.to_string()],
    )
    .expect("oracle rollout");
    json_lines(&text).expect("rollout json")
}

/// Python's state JSON as our EnvState, keeping the task fields our task declares.
fn env_state(v: &serde_json::Value, task_keys: &[String]) -> EnvState {
    let arr3 = |k: &str| -> [f64; 3] {
        let f = floats(&v[k]);
        [f[0], f[1], f[2]]
    };
    let mut task = BTreeMap::new();
    for k in task_keys {
        let value = v["task"].get(k).unwrap_or_else(|| panic!("Python env has no attribute {k}"));
        task.insert(k.clone(), floats(value));
    }
    EnvState {
        qpos: floats(&v["qpos"]),
        qvel: floats(&v["qvel"]),
        mocap_pos: floats(&v["mocap_pos"]),
        mocap_quat: floats(&v["mocap_quat"]),
        qacc_warmstart: floats(&v["qacc_warmstart"]),
        act: floats(&v["act"]),
        ctrl: floats(&v["ctrl"]),
        curr_path_length: v["curr_path_length"].as_u64().expect("len") as usize,
        prev_obs: floats(&v["prev_obs"]),
        rand_vec: floats(&v["rand_vec"]),
        init_tcp: arr3("init_tcp"),
        obj_init_pos: arr3("obj_init_pos"),
        target_pos: arr3("target_pos"),
        task,
    }
}

const OBS_TOL: f64 = 1e-9;
const REWARD_TOL: f64 = 1e-9;

fn check_injected(task: &str, lines: &[serde_json::Value]) {
    let mut env = metaworld::make(task).expect("make");
    env.set_goal(&floats(&lines[0]["state"]["rand_vec"])).expect("goal");
    env.reset().expect("reset");
    let task_keys: Vec<String> = env.state().task.keys().cloned().collect();
    let mut success_mismatch = 0;
    for line in &lines[1..] {
        let step = line["step"].as_u64().expect("step");
        env.restore(&env_state(&line["state"], &task_keys)).expect("restore");
        let ours = env.evaluate_current(&floats(&line["action"])).expect("evaluate");
        let (d, i) = max_abs_diff(&ours.obs, &floats(&line["obs"]));
        assert!(d <= OBS_TOL, "{task} step {step}: observation[{i}] differs by {d:e} after state injection");
        let py_reward = line["reward"].as_f64().expect("reward");
        assert!(
            (ours.reward - py_reward).abs() <= REWARD_TOL,
            "{task} step {step}: reward {} vs Python {py_reward}",
            ours.reward
        );
        let py_success = line["info"]["success"].as_bool().expect("success");
        if ours.info.success != py_success {
            success_mismatch += 1;
        }
        let py_truncated = line["truncated"].as_bool().expect("truncated");
        assert_eq!(ours.truncated, py_truncated, "{task} step {step}: truncated");
    }
    assert_eq!(success_mismatch, 0, "{task}: success differs on {success_mismatch} injected states");
}

/// Replays Python's actions open loop from reset; the largest hand gap (m).
fn replay_hand_gap(task: &str, lines: &[serde_json::Value]) -> f64 {
    let mut env = metaworld::make(task).expect("make");
    env.set_goal(&floats(&lines[0]["state"]["rand_vec"])).expect("goal");
    let obs = env.reset().expect("reset");
    let mut gap = max_abs_diff(&obs[..3], &floats(&lines[0]["obs"])[..3]).0;
    for line in &lines[1..] {
        let step = env.step(&floats(&line["action"])).expect("step");
        gap = gap.max(max_abs_diff(&step.obs[..3], &floats(&line["obs"])[..3]).0);
    }
    gap
}

/// Largest difference of our reset observation from Python's, after a reset to
/// another goal first (so model edits left by an earlier goal would show).
fn reset_gap(task: &str, line: &serde_json::Value) -> f64 {
    let mut env = metaworld::make(task).expect("make");
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(99);
    env.sample_goal(&mut rng);
    env.reset().expect("reset");
    env.set_goal(&floats(&line["state"]["rand_vec"])).expect("goal");
    let obs = env.reset().expect("reset");
    max_abs_diff(&obs, &floats(&line["obs"])).0
}

/// Our scripted policy, closed loop, on the same goal: the step of first success.
fn our_scripted_first_success(task: &str, goal: &[f64]) -> Option<u64> {
    let mut env = metaworld::make(task).expect("make");
    let policy = metaworld::policies::scripted(task).expect("policy");
    env.set_goal(goal).expect("goal");
    let mut obs = env.reset().expect("reset");
    loop {
        let step = env.step(&policy.act(&obs)).expect("step");
        if step.info.success {
            return Some(env.curr_path_length() as u64);
        }
        if step.truncated {
            return None;
        }
        obs = step.obs;
    }
}

fn python_first_success(lines: &[serde_json::Value]) -> Option<u64> {
    lines.iter().find(|l| l["info"]["success"].as_bool() == Some(true)).and_then(|l| l["step"].as_u64())
}

fn parity(task: &str) {
    let goals = goals(task, 2);
    // An oracle that returned nothing would make every check below vacuous.
    assert_eq!(goals.len(), 2, "{task}: the oracle gave {} goals, asked for 2", goals.len());
    for goal in goals {
        let scripted = python_rollout(task, &goal, "scripted", 500);
        // A rollout is its reset line plus one line per step (fewer only if it ended early).
        assert!(scripted.len() >= 2, "{task}: the oracle's scripted rollout has {} lines", scripted.len());
        check_injected(task, &scripted);
        let random = python_rollout(task, &goal, "random", 100);
        assert!(random.len() >= 2, "{task}: the oracle's random rollout has {} lines", random.len());
        check_injected(task, &random);

        // Open loop under random actions the hand moves freely (few contacts): the
        // gap is the weld/arm dynamics difference between the MuJoCo versions.
        let gap = replay_hand_gap(task, &random);
        // The reset observation (objects placed from the goal, hand settled) differs
        // only by the settling physics.
        let reset_gap = reset_gap(task, &random[0]);
        assert!(reset_gap < reset_gap_bound(task), "{task}: reset observation {reset_gap:.4} from Python's");
        // Closed loop the scripted policy corrects the physics difference, so both
        // environments must succeed on the same goals at nearly the same time.
        let ours = our_scripted_first_success(task, &goal);
        let py = python_first_success(&scripted);
        eprintln!("{task}: random-action hand gap {gap:.4} m; scripted first success ours {ours:?}, python {py:?}");
        assert!(gap < HAND_GAP_M, "{task}: hand {gap:.3} m from Python's under the same random actions");
        match (ours, py) {
            (Some(a), Some(b)) => assert!(
                a.abs_diff(b) <= first_success_slack(task, b),
                "{task}: scripted success at step {a}, Python at {b}"
            ),
            (None, None) => {}
            _ if OUTCOME_MAY_DIFFER.contains(&task) => {
                eprintln!("{task}: outcome differs on this goal (documented physics exception)")
            }
            _ => panic!("{task}: scripted success differs on goal {goal:?}: ours {ours:?}, python {py:?}"),
        }
    }
}

/// Open-loop hand gap bound: measured 1.4-1.6 mm over 100 random steps in free
/// space, up to 9.4 mm where random actions knock the door lock (12-14 mm
/// before the weld torquescale correction, see metaworld::env::WELD_TORQUESCALE_MUJOCO_2_2).
const HAND_GAP_M: f64 = 0.02;
/// Closed-loop first-success slack: 25 steps or a quarter of Python's time.
const FIRST_SUCCESS_SLACK_STEPS: u64 = 25;

/// Reset-observation bound, `HAND_GAP_M` but for tasks whose reset leaves an
/// object where the hand-reset physics dropped it.
/// coffee-pull, coffee-push: during the 50-step hand reset the mug falls from
/// its XML start (z 0.1) and settles; `_set_obj_xyz` then moves only its
/// position, so the reset observation keeps the settled orientation. It yaws
/// to quaternion z +0.0119 in MuJoCo 2.2.2 and -0.0298 in MuJoCo 3.3 (same
/// mass, inertia and inertial frame in both compiled models), the same 0.0417
/// on all 50 MT1 goals; the hand differs by 0.0014 and every other reset value
/// matches to 0. State injection is exact (1e-9) on every step, and both
/// scripted experts succeed on 50/50 goals. Bound 0.05 (the replay keeps the
/// hand itself within `HAND_GAP_M`).
fn reset_gap_bound(task: &str) -> f64 {
    match task {
        "coffee-pull" | "coffee-push" => 0.05,
        _ => HAND_GAP_M,
    }
}

/// door-lock: on about 17 of 50 goals Python's first push leaves the lock at
/// z = 0.1334, just above the 0.131 success line, and its expert pushes a second
/// time (success at ~115 steps); ours reaches 0.1298 on the first push (~60
/// steps). The lock already rests differently after reset (joint angle 0.0074 in
/// MuJoCo 3.3, 0.0026 in 2.2.2, same mass), state injection is exact, and both
/// succeed on all 50 goals, so the bound is one extra push: 70 steps.
/// box-close: on 8 of 50 goals the closed-loop outcome differs (ours 47/50,
/// Python 43/50; Python's expert never closes the lid on parity goal 1, ours
/// does at step 108). Injecting all 500 states of each of those 8 Python runs
/// gives observations within 4.3e-15 and rewards within 2e-14 of Python's with no
/// success mismatch: the finger-lid contacts differ between MuJoCo 2.2.2 and
/// 3.3.0, not the task code. The success rate is still bounded in
/// tests/scripted_success.rs.
const OUTCOME_MAY_DIFFER: &[&str] = &["box-close"];

fn first_success_slack(task: &str, python_steps: u64) -> u64 {
    match task {
        "door-lock" => 70,
        // box-close: ours succeeds up to 73 steps after Python (same contacts as above).
        "box-close" => 80,
        _ => FIRST_SUCCESS_SLACK_STEPS.max(python_steps / 4),
    }
}

macro_rules! parity_tests {
    ($($name:ident => $task:literal),* $(,)?) => {
        $(#[test] fn $name() { parity($task); })*
    };
}

crl_tests::for_each_task!(parity_tests);
