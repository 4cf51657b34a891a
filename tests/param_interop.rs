//! A node's parameters as ROS 2's parameter tools reach them
//! (`transport::param_services`), on both service mappings:
//!
//! - the policy node from an independent Python Cyclone DDS peer shaped like
//!   rmw_cyclonedds (`tests/python/param_peer.py`, hand-written
//!   rcl_interfaces types): list, get, types, describe, set (taken, read-only,
//!   undeclared, wrong type), set atomically (all or nothing), /parameter_events;
//! - the policy node on the Fast DDS ("enhanced") mapping from a Rust
//!   client: `deterministic` set at run time changes what it serves (the
//!   actor's mean, then draws from its Gaussian, then the mean again).
//!
//! Domain 165 (the parts one after the other; the nodes take their domain
//! from `ROS_DOMAIN_ID`, set once before any node starts).

use anyhow::{Context, Result};
use crl_msgs::crl_msgs::srv::{Act_Request, Act_Response};
use crl_msgs::rcl_interfaces::msg::{Parameter, ParameterType, ParameterValue};
use crl_msgs::rcl_interfaces::srv::{
    GetParameters_Request, GetParameters_Response, SetParameters_Request, SetParameters_Response,
};
use crl_tests::{json_lines, run_python, Stop};
use rand::SeedableRng;
use serde_json::json;
use std::time::Duration;
use transport::runtime::Shutdown;
use transport::{Node, RosArgs};

const DOMAIN: u16 = 165;

fn from_a_python_peer() -> Result<()> {
    let args = RosArgs::parse(["--ros-args", "-p", "policy:=scripted"])?;
    let shutdown = Shutdown::new();
    let stop = Stop(shutdown.clone());
    let policy = std::thread::spawn(move || policy_node::run(&args, &shutdown));
    let out = run_python("param_peer.py", &["--domain", &DOMAIN.to_string(), "--node", "/crl/policy"]);
    drop(stop);
    policy.join().map_err(|_| anyhow::anyhow!("policy_node panicked"))??;
    let r = json_lines(&out?)?.pop().context("the peer printed nothing")?;
    let names: Vec<&str> = r["names"].as_array().context("names")?.iter().filter_map(|v| v.as_str()).collect();
    // What the node read at start, with its defaults: its declarations.
    for n in ["autostart", "deterministic", "obs_dim", "policy", "service_mapping", "use_sim_time", "weights_topic"] {
        assert!(names.contains(&n), "{n} not listed: {names:?}");
    }
    assert_eq!(r["values"], json!(["scripted", metaworld::OBS_DIM, true]));
    let t = |x: u8| json!(x);
    assert_eq!(
        r["types"],
        json!([
            t(ParameterType::PARAMETER_STRING),
            t(ParameterType::PARAMETER_INTEGER),
            t(ParameterType::PARAMETER_BOOL)
        ])
    );
    assert_eq!(r["get_undeclared"], 0, "an undeclared name: no values, as rclcpp");
    assert_eq!(r["read_only"], json!({"policy": true, "obs_dim": true, "deterministic": false}));
    assert_eq!(r["set_deterministic"], json!({"ok": true, "reason": ""}));
    let refused = |k: &str, word: &str| {
        assert_eq!(r[k]["ok"], false, "{k}: {}", r[k]);
        assert!(r[k]["reason"].as_str().unwrap_or("").contains(word), "{k}: {}", r[k]);
    };
    refused("set_read_only", "read-only");
    refused("set_undeclared", "not declared");
    refused("set_wrong_type", "Wrong parameter type");
    refused("atomic", "read-only");
    // The atomic set took nothing: deterministic is still false.
    assert_eq!(r["after"], json!([false, metaworld::OBS_DIM]));
    assert_eq!(r["events"], json!([{"node": "/crl/policy", "changed": [["deterministic", false]]}]));
    Ok(())
}

fn on_the_enhanced_mapping() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let weights = dir.path().join("actor.safetensors");
    let spec = rl::ActorSpec {
        obs_dim: metaworld::OBS_DIM,
        act_dim: metaworld::ACT_DIM,
        n_heads: 1,
        mlp: rl::MlpConfig::relu(&[32, 32]),
        log_std_min: -5.0,
        log_std_max: 2.0,
    };
    let actor = rl::Actor::new(spec, &mut rand_chacha::ChaCha8Rng::seed_from_u64(4)).context("actor")?;
    std::fs::write(&weights, actor.to_safetensors()?)?;
    let mapping = ["--ros-args", "-p", "service_mapping:=enhanced"];
    let w = format!("weights:={}", weights.display());
    let args = RosArgs::parse(mapping.into_iter().chain(["-p", &w, "-p", "tasks:=[reach]"]))?;
    let shutdown = Shutdown::new();
    let stop = Stop(shutdown.clone());
    let mut node = Node::new("param_test", &RosArgs::parse(mapping)?, None)?;
    let set = node.client::<SetParameters_Request, SetParameters_Response>("/crl/policy/set_parameters")?;
    let get = node.client::<GetParameters_Request, GetParameters_Response>("/crl/policy/get_parameters")?;
    let act = node.client::<Act_Request, Act_Response>("/crl/policy/act")?;
    let sd = shutdown.clone();
    let policy = std::thread::spawn(move || policy_node::run(&args, &sd));
    let wait = Duration::from_secs(30);
    for ready in [set.wait_ready(&node, wait), get.wait_ready(&node, wait), act.wait_ready(&node, wait)] {
        ready.context("the policy node's services on the enhanced mapping")?;
    }
    let call = Duration::from_secs(10);
    let obs: Vec<f64> = (0..metaworld::OBS_DIM).map(|k| (k as f64 * 0.37).sin() * 0.3).collect();
    let act_once = || -> Result<Vec<f64>> {
        let r = futures::executor::block_on(
            act.call(Act_Request { task: "reach".into(), observation: obs.clone() }, call),
        )?;
        anyhow::ensure!(r.ok, "act: {}", r.message);
        Ok(r.action)
    };
    let deterministic = |b: bool| -> Result<()> {
        let value = ParameterValue { r#type: ParameterType::PARAMETER_BOOL, bool_value: b, ..Default::default() };
        let req = SetParameters_Request { parameters: vec![Parameter { name: "deterministic".into(), value }] };
        let r = futures::executor::block_on(set.call(req, call))?;
        anyhow::ensure!(r.results.len() == 1 && r.results[0].successful, "set deterministic:={b}: {:?}", r.results);
        Ok(())
    };
    let got = futures::executor::block_on(get.call(GetParameters_Request { names: vec!["tasks".into()] }, call))?;
    assert_eq!(got.values.len(), 1);
    assert_eq!(got.values[0].string_array_value, ["reach"], "{got:?}");
    let mean = act_once()?;
    assert_eq!(act_once()?, mean, "the mean action, every time");
    deterministic(false)?;
    let (a, b) = (act_once()?, act_once()?);
    assert!(a != mean && b != mean && a != b, "draws from the Gaussian: {a:?} {b:?} (mean {mean:?})");
    assert!(a.iter().chain(&b).all(|x| x.abs() < 1.0), "squashed: {a:?} {b:?}");
    deterministic(true)?;
    assert_eq!(act_once()?, mean, "the mean again");
    drop(stop);
    policy.join().map_err(|_| anyhow::anyhow!("policy_node panicked"))??;
    Ok(())
}

#[test]
fn parameters_reach_ros2_param_tools_on_both_service_mappings() -> Result<()> {
    // Before any node exists; nothing else in this binary reads it.
    std::env::set_var("ROS_DOMAIN_ID", DOMAIN.to_string());
    from_a_python_peer().context("policy_node from the Python peer (cyclone mapping)")?;
    on_the_enhanced_mapping().context("policy_node on the enhanced mapping")?;
    Ok(())
}
