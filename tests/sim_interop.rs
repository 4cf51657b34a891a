//! The driver contract of nodes/sim_node, probed by an independent ROS 2 peer:
//! Python Cyclone DDS (`tests/python/driver_probe.py`, hand-written types in
//! `tests/python/crl_idl.py`). The probe switches tasks (a known one, an
//! unknown one), engages itself, resets, steps once, repeats that action (answered
//! again), sends a stale, a short,
//! a NaN and a foreign action (none may step), steps again, releases the
//! driver; sim_node's own counters must then say exactly that.
//!
//! The same probe against the Python Meta-World driver (`mw_driver.py`) shows
//! that the second driver keeps the contract the same way, counter for counter.
//!
//! Domains 150 (sim_node) and 151 (mw_driver). sim_node takes its domain
//! from `ROS_DOMAIN_ID`, so this binary sets it once, before any node starts.

use anyhow::{bail, Context, Result};
use crl_tests::{json_lines, ref_venv, repo_root, run_python, Reap, Stop};
use std::process::{Command, Stdio};
use std::time::Instant;
use transport::runtime::Shutdown;
use transport::RosArgs;

const SIM_DOMAIN: u16 = 150;
const PY_DRIVER_DOMAIN: u16 = 151;

const ARM_JOINTS: [&str; 9] =
    ["right_j0", "right_j1", "right_j2", "right_j3", "right_j4", "right_j5", "right_j6", "r_close", "l_close"];

/// What the probe reports; the checks every driver must pass.
fn check_probe(out: &str) -> Result<serde_json::Value> {
    let lines = json_lines(out)?;
    let r = lines.last().context("probe printed nothing")?.clone();
    let known: Vec<&str> =
        r["unknown_task"]["known_tasks"].as_array().context("known_tasks")?.iter().filter_map(|v| v.as_str()).collect();
    assert_eq!(known.len(), 50, "known_tasks: {known:?}");
    let mut ours = metaworld::task_names();
    ours.sort_unstable();
    let mut theirs = known.clone();
    theirs.sort_unstable();
    assert_eq!(theirs, ours, "known_tasks are Meta-World's 50 tasks");
    assert_eq!(r["unknown_task"]["ok"], false);
    assert!(r["unknown_task"]["message"].as_str().unwrap_or("").contains("no-such-task"), "{}", r["unknown_task"]);

    assert_eq!(r["reset"]["task"], "push");
    assert_eq!(r["reset"]["step"], 0);
    assert_eq!(r["reset"]["frame_id"], "world");
    assert_eq!(crl_tests::floats(&r["reset"]["obs"]).len(), 39);
    assert_eq!(r["step1"]["step"], 1);
    assert_eq!(r["step1"]["episode"], r["reset"]["episode"]);
    assert_eq!(crl_tests::floats(&r["step1"]["obs"]).len(), 39);
    for k in ["stale", "short", "nan", "other_source"] {
        assert_eq!(r["dropped"][k], true, "{k}");
    }

    let js = &r["joint_states"];
    let names: Vec<&str> = js["name"].as_array().context("name")?.iter().filter_map(|v| v.as_str()).collect();
    assert_eq!(names, ARM_JOINTS, "JointState names");
    let pos = crl_tests::floats(&js["position"]);
    assert_eq!(pos.len(), 9);
    assert!(pos.iter().all(|p| p.is_finite() && p.abs() < 4.0), "JointState positions {pos:?}");
    // One JointState per published observation (reset + 2 steps); best effort
    // on loopback loses none in practice, but allow it.
    let n = js["count"].as_u64().context("count")?;
    assert!((1..=3).contains(&n), "{n} JointState samples for 3 observations");
    Ok(r)
}

fn sim_node_keeps_the_contract() -> Result<()> {
    let args = RosArgs::parse(["--ros-args", "-p", "task:=reach", "-p", "seed:=3"])?;
    let shutdown = Shutdown::new();
    let stop = Stop(shutdown.clone());
    let sim = std::thread::spawn(move || sim_node::run(&args, &shutdown));
    let t0 = Instant::now();
    let probe = run_python("driver_probe.py", &["--domain", &SIM_DOMAIN.to_string(), "--task", "push"]);
    drop(stop);
    let stats = sim.join().map_err(|_| anyhow::anyhow!("sim_node panicked"))??;
    let r = check_probe(&probe?)?;
    eprintln!("sim_node probed in {:.1} s; stats {stats:?}", t0.elapsed().as_secs_f64());
    assert_eq!(r["reset"]["episode"], 1);
    let want = sim_node::SimStats {
        steps: 2,
        resets: 1,
        actions: transport::driver::Unstepped {
            stale: 1,
            repeats: 1,     // the action for step 0 again: answered with step 1's observation again
            not_engaged: 2, // the foreign source, and the action after the release
            invalid: 2,     // 3 values; a NaN
            after_end: 0,
        },
        malformed: 0,
        switches: 1,
        ..Default::default()
    };
    assert_eq!(stats, want);
    // /clock reaches a Cyclone reader of rosgraph_msgs/Clock (the type ROS 2
    // tools use; Cyclone matches by type name): 12.5 ms of simulated time per
    // step, two steps (best effort: a sample may be lost on the way).
    let clock: Vec<u64> =
        r["clock_nanos"].as_array().context("clock_nanos")?.iter().filter_map(|v| v.as_u64()).collect();
    assert!(!clock.is_empty(), "no /clock sample reached the Cyclone peer");
    assert!(clock.iter().all(|&t| t % 12_500_000 == 0 && (1..=2).contains(&(t / 12_500_000))), "/clock {clock:?}");
    Ok(())
}

fn python_driver_keeps_the_same_contract() -> Result<()> {
    let python = ref_venv().join("bin/python");
    if !python.exists() {
        bail!("{} not found: run `scripts/setup.sh ref` to create the reference venv", python.display());
    }
    let mut driver = Reap(
        Command::new(&python)
            .arg(repo_root().join("tests/python/mw_driver.py"))
            .args(["--domain", &PY_DRIVER_DOMAIN.to_string(), "--task", "reach", "--timeout", "80"])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .context("starting mw_driver.py")?,
    );
    let probe = run_python("driver_probe.py", &["--domain", &PY_DRIVER_DOMAIN.to_string(), "--task", "push"]);
    drop(driver.0.stdin.take()); // tells the driver to stop and print its counters
    let status = driver.0.wait()?;
    let out = std::io::read_to_string(driver.0.stdout.take().context("stdout")?)?;
    let err = std::io::read_to_string(driver.0.stderr.take().context("stderr")?)?;
    assert!(status.success(), "mw_driver.py failed: {err}");
    let r = check_probe(&probe?)?;
    assert_eq!(r["reset"]["episode"], 1);
    let stats = json_lines(&out)?.last().context("mw_driver printed nothing")?["stats"].clone();
    assert_eq!(
        stats,
        serde_json::json!({"steps": 2, "resets": 1, "stale": 1, "repeats": 1, "not_engaged": 2, "invalid": 2, "after_end": 0, "switches": 1}),
        "mw_driver counters"
    );
    Ok(())
}

#[test]
fn drivers_keep_the_contract_for_a_python_cyclonedds_peer() -> Result<()> {
    // Before any node exists; nothing else in this binary reads it.
    std::env::set_var("ROS_DOMAIN_ID", SIM_DOMAIN.to_string());
    // Both at once: they are on different domains.
    let py = std::thread::spawn(python_driver_keeps_the_same_contract);
    let rust = sim_node_keeps_the_contract();
    let py = py.join().map_err(|_| anyhow::anyhow!("python driver check panicked"))?;
    rust.context("sim_node")?;
    py.context("mw_driver.py")?;
    Ok(())
}
