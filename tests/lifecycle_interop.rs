//! The managed nodes (REP-2006, `transport::lifecycle`) as ROS 2's lifecycle
//! tooling drives them, on both service mappings:
//!
//! - the simulator (started `autostart:=false`) from an independent Python
//!   Cyclone DDS peer shaped like rmw_cyclonedds (`tests/python/lifecycle_peer.py`,
//!   hand-written lifecycle_msgs types): states, transitions by id and by
//!   label, refusals, the work gated on `active`, the transition events, and
//!   a `shutdown` that stops the node by itself;
//! - the policy node from a Rust client on the Fast DDS ("enhanced") mapping.
//!
//! Domain 164 (both parts, one after the other: the nodes take their domain
//! from `ROS_DOMAIN_ID`, set once before any node starts).

use anyhow::{Context, Result};
use crl_msgs::crl_msgs::srv::{Act_Request, Act_Response};
use crl_msgs::lifecycle_msgs::msg::{Transition, TransitionEvent};
use crl_msgs::lifecycle_msgs::srv::{ChangeState_Request, ChangeState_Response, GetState_Request, GetState_Response};
use crl_tests::{json_lines, run_python, Stop};
use serde_json::json;
use std::time::{Duration, Instant};
use transport::runtime::Shutdown;
use transport::{Node, RosArgs};

const DOMAIN: u16 = 164;

/// Waits up to 60 s for a node thread that must stop by itself.
fn joined<T>(h: std::thread::JoinHandle<Result<T>>, what: &str) -> Result<T> {
    let t0 = Instant::now();
    while !h.is_finished() {
        anyhow::ensure!(t0.elapsed() < Duration::from_secs(60), "{what} did not stop after its lifecycle shutdown");
        std::thread::sleep(Duration::from_millis(50));
    }
    h.join().map_err(|_| anyhow::anyhow!("{what} panicked"))?
}

fn sim_from_a_python_peer() -> Result<()> {
    let args = RosArgs::parse(["--ros-args", "-p", "task:=reach", "-p", "autostart:=false"])?;
    let shutdown = Shutdown::new();
    let stop = Stop(shutdown.clone());
    let sim = std::thread::spawn(move || sim_node::run(&args, &shutdown));
    let out = run_python("lifecycle_peer.py", &["--domain", &DOMAIN.to_string(), "--node", "/crl/sim"]);
    // The peer's last call was `shutdown`: the node stops without the flag.
    let stats = joined(sim, "sim_node");
    drop(stop);
    let r = json_lines(&out?)?.pop().context("the peer printed nothing")?;
    let stats = stats?;
    let states: Vec<(u64, String)> = r["available_states"]
        .as_array()
        .context("available_states")?
        .iter()
        .map(|s| (s[0].as_u64().unwrap_or(99), s[1].as_str().unwrap_or("").to_string()))
        .collect();
    let want: Vec<(u64, String)> = [
        (1, "unconfigured"),
        (2, "inactive"),
        (3, "active"),
        (4, "finalized"),
        (10, "configuring"),
        (11, "cleaningup"),
        (12, "shuttingdown"),
        (13, "activating"),
        (14, "deactivating"),
    ]
    .iter()
    .map(|(i, l)| (*i, l.to_string()))
    .collect();
    assert_eq!(states, want);
    assert_eq!(r["initial_state"], "unconfigured");
    assert_eq!(
        r["transitions_unconfigured"],
        json!([[1, "configure", "unconfigured", "configuring"], [5, "shutdown", "unconfigured", "shuttingdown"]])
    );
    assert!(r["reset_unconfigured"].as_str().unwrap_or("").contains("unconfigured"), "{}", r["reset_unconfigured"]);
    assert_eq!(r["activate_from_unconfigured"], false, "activate is not available from unconfigured");
    assert_eq!(r["state_after_refusal"], "unconfigured");
    assert_eq!(r["configure_by_label"], true);
    assert_eq!(r["state_configured"], "inactive");
    assert_eq!(
        r["transitions_inactive"],
        json!([
            [2, "cleanup", "inactive", "cleaningup"],
            [3, "activate", "inactive", "activating"],
            [6, "shutdown", "inactive", "shuttingdown"]
        ])
    );
    assert!(r["reset_inactive"].as_str().unwrap_or("").contains("inactive"), "{}", r["reset_inactive"]);
    assert_eq!(r["activate"], true);
    assert_eq!(r["state_active"], "active");
    assert_eq!(r["stepped_active"][1], 1);
    assert_eq!(r["deactivate"], true);
    assert_eq!(r["state_deactivated"], "inactive");
    assert_eq!(r["reactivate"], true);
    // Deactivation ended the episode: the next reset starts a new one.
    assert_eq!(r["episodes"], json!([1, 2]));
    let graph = r["graph"].as_array().context("graph")?;
    assert_eq!(graph.len(), 17, "{graph:?}");
    assert!(graph.contains(&json!([10, "transition_success", "configuring", "inactive"])), "{graph:?}");
    assert!(graph.contains(&json!([31, "transition_failure", "activating", "inactive"])), "{graph:?}");
    assert_eq!(r["shutdown"], true);
    // Two events per transition taken (into the transition state, out of it),
    // none for the refused one.
    assert_eq!(
        r["events"],
        json!([
            [1, "configure", "unconfigured", "configuring"],
            [10, "transition_success", "configuring", "inactive"],
            [3, "activate", "inactive", "activating"],
            [30, "transition_success", "activating", "active"],
            [4, "deactivate", "active", "deactivating"],
            [40, "transition_success", "deactivating", "inactive"],
            [3, "activate", "inactive", "activating"],
            [30, "transition_success", "activating", "active"],
            [7, "shutdown", "active", "shuttingdown"],
            [50, "transition_success", "shuttingdown", "finalized"]
        ])
    );
    // Exactly one step (while active); the action sent while inactive dropped.
    assert_eq!((stats.steps, stats.resets, stats.inactive), (1, 2, 1), "{stats:?}");
    Ok(())
}

fn policy_on_the_enhanced_mapping() -> Result<()> {
    let mapping = ["--ros-args", "-p", "service_mapping:=enhanced"];
    let args = RosArgs::parse(mapping.into_iter().chain(["-p", "policy:=scripted", "-p", "autostart:=false"]))?;
    let shutdown = Shutdown::new();
    let stop = Stop(shutdown.clone());
    let mut node = Node::new("lifecycle_test", &RosArgs::parse(mapping)?, None)?;
    let change = node.client::<ChangeState_Request, ChangeState_Response>("/crl/policy/change_state")?;
    let get_state = node.client::<GetState_Request, GetState_Response>("/crl/policy/get_state")?;
    let act = node.client::<Act_Request, Act_Response>("/crl/policy/act")?;
    let events = node.subscription::<TransitionEvent>("/crl/policy/transition_event", transport::qos::control())?;
    let policy = std::thread::spawn(move || policy_node::run(&args, &shutdown));
    let wait = Duration::from_secs(30);
    for ready in [change.wait_ready(&node, wait), get_state.wait_ready(&node, wait), act.wait_ready(&node, wait)] {
        ready.context("the policy node's services on the enhanced mapping")?;
    }
    let t0 = Instant::now();
    while events.publisher_count(&node) == 0 {
        anyhow::ensure!(t0.elapsed() < wait, "transition_event never matched");
        std::thread::sleep(Duration::from_millis(20));
    }
    // Taken as they come: RustDDS forgets what a reader holds of a writer
    // that went away (the node, once finalized).
    let events_done = Shutdown::new();
    let done = events_done.clone();
    let _stop_reading = events_done.trigger_on_drop();
    let events_seen = std::thread::spawn(move || {
        let mut seen = Vec::new();
        while !done.is_set() {
            if let Some(Ok((e, _))) =
                futures::executor::block_on(transport::with_timeout(Duration::from_millis(200), events.recv()))
            {
                seen.push((e.transition.id, e.goal_state.label));
            }
        }
        seen
    });
    let call = Duration::from_secs(10);
    let state = || -> Result<u8> {
        Ok(futures::executor::block_on(get_state.call(GetState_Request::default(), call))?.current_state.id)
    };
    let set = |id: u8, label: &str| -> Result<bool> {
        let req = ChangeState_Request { transition: Transition { id, label: label.into() } };
        Ok(futures::executor::block_on(change.call(req, call))?.success)
    };
    let obs: Vec<f64> = vec![0.0; metaworld::OBS_DIM];
    let act_once = || -> Result<Act_Response> {
        Ok(futures::executor::block_on(act.call(Act_Request { task: "reach".into(), observation: obs.clone() }, call))?)
    };
    assert_eq!(state()?, 1, "starts unconfigured");
    let r = act_once()?;
    assert!(!r.ok && r.message.contains("unconfigured"), "{r:?}");
    assert!(!set(99, "")?, "an unknown transition is refused");
    assert!(set(Transition::TRANSITION_CONFIGURE, "")? && set(Transition::TRANSITION_ACTIVATE, "")?);
    assert_eq!(state()?, 3, "active");
    let r = act_once()?;
    assert!(r.ok && r.action.len() == metaworld::ACT_DIM, "{r:?}");
    assert!(set(0, "deactivate")?);
    let r = act_once()?;
    assert!(!r.ok && r.message.contains("inactive"), "{r:?}");
    assert!(set(0, "shutdown")?);
    let stats = joined(policy, "policy_node");
    drop(stop);
    events_done.trigger();
    let stats = stats?;
    assert_eq!((stats.act_ok, stats.inactive), (1, 2), "{stats:?}");
    let seen = events_seen.join().map_err(|_| anyhow::anyhow!("event reader panicked"))?;
    let want: Vec<(u8, String)> = [
        (1, "configuring"),
        (10, "inactive"),
        (3, "activating"),
        (30, "active"),
        (4, "deactivating"),
        (40, "inactive"),
        (6, "shuttingdown"),
        (50, "finalized"),
    ]
    .iter()
    .map(|(i, l)| (*i, l.to_string()))
    .collect();
    assert_eq!(seen, want);
    Ok(())
}

#[test]
fn managed_nodes_follow_rep_2006_on_both_service_mappings() -> Result<()> {
    // Before any node exists; nothing else in this binary reads it.
    std::env::set_var("ROS_DOMAIN_ID", DOMAIN.to_string());
    sim_from_a_python_peer().context("sim_node from the Python peer (cyclone mapping)")?;
    policy_on_the_enhanced_mapping().context("policy_node on the enhanced mapping")?;
    Ok(())
}
