//! Replaying a recording into the policy node reproduces the recorded actions.
//!
//! 1. Record: sim_node (reach) driven by policy_node (an offline actor from a
//!    file) for one full episode in lockstep, recorder_node recording
//!    `sim/observation` and `sim/action` into an MCAP file.
//! 2. Replay: a fresh policy_node with the same weights, engaged through a
//!    stand-in `sim/engage` (no simulator at all); `record::play` with the
//!    original timing publishes only the recorded observations, and the
//!    actions the policy node answers are collected.
//!
//! Every recorded policy action (by episode and step) must come back with the
//! identical values; the recording must hold the whole episode.
//!
//! Domain 153; nodes here take it from `ROS_DOMAIN_ID`, set once before any
//! node starts, and the two phases never overlap.

use anyhow::{ensure, Context, Result};
use crl_msgs::crl_msgs::msg::{Action, Observation};
use crl_msgs::crl_msgs::srv::{Engage_Request, Engage_Response, Reset_Request, Reset_Response};
use futures::executor::block_on;
use rand::SeedableRng;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use transport::node::with_timeout;
use transport::runtime::{serve_until, Shutdown};
use transport::{names, qos, Client, Node, RosArgs};

const DOMAIN: u16 = 153;
const CALL: Duration = Duration::from_secs(10);
const MAX_STEPS: u32 = 500;
/// The recorded (absolute) topic names under the default namespace.
const OBS_TOPIC: &str = "/crl/sim/observation";
const ACT_TOPIC: &str = "/crl/sim/action";

type Key = (u32, u32);

fn weights(dir: &Path) -> Result<String> {
    let spec = rl::ActorSpec {
        obs_dim: metaworld::OBS_DIM,
        act_dim: metaworld::ACT_DIM,
        n_heads: 1,
        mlp: rl::MlpConfig::relu(&[64, 64]),
        log_std_min: -5.0,
        log_std_max: 2.0,
    };
    let actor = rl::Actor::new(spec, &mut rand_chacha::ChaCha8Rng::seed_from_u64(11))?;
    let p = dir.join("actor.safetensors");
    std::fs::write(&p, actor.to_safetensors()?)?;
    Ok(p.display().to_string())
}

fn policy_args(weights: &str) -> Result<RosArgs> {
    Ok(RosArgs::parse(["--ros-args", "-p", &format!("weights:={weights}"), "-p", "tasks:=[reach]"])?)
}

fn engage(node: &Node, c: &Client<Engage_Request, Engage_Response>) -> Result<()> {
    c.wait_ready(node, CALL)?;
    let mut last = String::new();
    for _ in 0..10 {
        // policy/engage asks sim/engage; that client may not have matched yet.
        let r = c.call_idempotent(Engage_Request { driver: String::new(), engage: true }, CALL, 3)?;
        if r.ok && r.driver == "/crl/policy" {
            return Ok(());
        }
        last = format!("{r:?}");
        std::thread::sleep(Duration::from_millis(300));
    }
    anyhow::bail!("policy/engage: {last}")
}

/// Phase 1: one lockstep episode of the policy on sim_node, recorded.
fn record_episode(mcap: &Path, weights: &str) -> Result<()> {
    let nodes = Shutdown::new();
    let recorder_stop = Shutdown::new();
    let counts = Arc::new(Mutex::new(BTreeMap::<String, u64>::new()));
    std::thread::scope(|s| -> Result<()> {
        let sd = nodes.clone();
        s.spawn(move || sim_node::run(&RosArgs::parse(["--ros-args", "-p", "task:=reach"]).expect("args"), &sd));
        let (sd, args) = (nodes.clone(), policy_args(weights)?);
        s.spawn(move || policy_node::run(&args, &sd));
        let rec_args = RosArgs::parse([
            "--ros-args".to_string(),
            "-p".into(),
            format!("output:={}", mcap.display()),
            "-p".into(),
            "topics:=[sim/observation, sim/action]".into(),
        ])?;
        let (sd, c) = (recorder_stop.clone(), counts.clone());
        let recorder = s.spawn(move || {
            let o = recorder_node::Options { received_by_topic: Some(c), ..Default::default() };
            recorder_node::run_with(&rec_args, &sd, &o)
        });
        let run = || -> Result<()> {
            let mut node = Node::new("replay_test", &RosArgs::default(), None)?;
            let reset = node.client::<Reset_Request, Reset_Response>(names::SIM_RESET)?;
            let policy_engage = node.client::<Engage_Request, Engage_Response>(names::POLICY_ENGAGE)?;
            let obs = node.subscription::<Observation>(names::SIM_OBSERVATION, qos::control())?;
            engage(&node, &policy_engage)?;
            reset.wait_ready(&node, CALL)?;
            let count = |t: &str| counts.lock().unwrap().get(t).copied().unwrap_or(0);
            // Episode 1 warms up discovery: a reliable, volatile reader only
            // gets what is written after it has matched the writer, so the
            // recorder must have taken samples of both writers (sim_node's
            // observations, policy_node's actions) before the episode that counts.
            let t0 = Instant::now();
            loop {
                episode(&reset, &obs)?;
                if count(OBS_TOPIC) > 0 && count(ACT_TOPIC) > 0 {
                    break;
                }
                ensure!(t0.elapsed() < Duration::from_secs(60), "the recorder never received both topics");
            }
            let before = (count(OBS_TOPIC), count(ACT_TOPIC));
            episode(&reset, &obs)?;
            // The whole last episode reached the recorder (writers still alive).
            let t0 = Instant::now();
            while count(OBS_TOPIC) < before.0 + u64::from(MAX_STEPS) + 1
                || count(ACT_TOPIC) < before.1 + u64::from(MAX_STEPS)
            {
                ensure!(t0.elapsed() < Duration::from_secs(30), "recorder has {:?}", counts.lock().unwrap());
                std::thread::sleep(Duration::from_millis(20));
            }
            Ok(())
        };
        let r = run();
        recorder_stop.trigger();
        let stats = recorder.join();
        nodes.trigger();
        r?;
        let stats = stats.map_err(|_| anyhow::anyhow!("recorder panicked"))??;
        ensure!(stats.malformed + stats.receive_errors == 0, "{stats:?}");
        Ok(())
    })
}

/// One lockstep episode of whoever drives sim_node: reset, then observations
/// until the episode is truncated.
fn episode(reset: &Client<Reset_Request, Reset_Response>, obs: &transport::Subscription<Observation>) -> Result<()> {
    let r = reset.call_idempotent(Reset_Request { seed: 0 }, CALL, 3)?;
    ensure!(r.ok, "reset: {}", r.message);
    let ep = r.observation.episode;
    loop {
        let (o, _) = block_on(with_timeout(CALL, obs.recv())).context("no observation for 10 s")??;
        if o.episode == ep && o.truncated {
            return Ok(());
        }
    }
}

/// (episode, step) → values, from the recording: the observations, and the
/// actions the policy node sent.
fn recorded(mcap: &Path) -> Result<(BTreeMap<Key, Vec<u8>>, BTreeMap<Key, Vec<f64>>)> {
    let (mut obs, mut act) = (BTreeMap::new(), BTreeMap::new());
    record::for_each_message(mcap, |m| {
        if m.topic == OBS_TOPIC {
            let o: Observation = crl_msgs::from_cdr(m.data).map_err(|e| record::Error::Config(e.to_string()))?;
            obs.insert((o.episode, o.step), m.data.to_vec());
        } else if m.topic == ACT_TOPIC {
            let a: Action = crl_msgs::from_cdr(m.data).map_err(|e| record::Error::Config(e.to_string()))?;
            if a.source == "/crl/policy" {
                act.insert((a.episode, a.step), a.action);
            }
        }
        Ok(())
    })?;
    Ok((obs, act))
}

/// Phase 2: the recorded observations played into a fresh policy node.
fn replay(mcap: &Path, weights: &str, want: &BTreeMap<Key, Vec<f64>>) -> Result<BTreeMap<Key, Vec<f64>>> {
    let nodes = Shutdown::new();
    std::thread::scope(|s| -> Result<BTreeMap<Key, Vec<f64>>> {
        let (sd, args) = (nodes.clone(), policy_args(weights)?);
        let policy = s.spawn(move || policy_node::run(&args, &sd));
        let run = || -> Result<BTreeMap<Key, Vec<f64>>> {
            let mut node = Node::new("replay_driver", &RosArgs::default(), None)?;
            // Stands in for the driver's engage service: no simulator runs.
            let engage_srv = node.server::<Engage_Request, Engage_Response>(names::SIM_ENGAGE)?;
            let policy_engage = node.client::<Engage_Request, Engage_Response>(names::POLICY_ENGAGE)?;
            let actions = node.subscription::<Action>(
                names::SIM_ACTION,
                transport::qos::QosClass::Control.deep(transport::replay::DEFAULT_DEPTH),
            )?;
            let driver_stop = Shutdown::new();
            let got = std::thread::scope(|s2| -> Result<BTreeMap<Key, Vec<f64>>> {
                let sd = driver_stop.clone();
                s2.spawn(move || {
                    serve_until(&engage_srv, &sd, |r| Engage_Response {
                        ok: true,
                        message: String::new(),
                        driver: if r.engage { r.driver } else { String::new() },
                    })
                });
                // The stand-in stops however this scope ends.
                let _stop = crl_tests::Stop(driver_stop.clone());
                engage(&node, &policy_engage)?;
                let mut player = Node::new("replay_player", &RosArgs::default(), None)?;
                let mut sink = transport::replay::DdsSink::new(&mut player, transport::replay::DEFAULT_DEPTH);
                sink.prepare([(OBS_TOPIC, <Observation as crl_msgs::RosMessage>::TYPE_NAME)])?;
                let missing = sink.wait_for_subscribers(Duration::from_secs(30));
                ensure!(missing.is_empty(), "no subscriber on {missing:?}");
                std::thread::sleep(Duration::from_millis(1000));
                let options = record::PlayOptions {
                    topics: record::TopicFilter { include: vec![OBS_TOPIC.into()], exclude: vec![] },
                    timing: record::Timing::Original { rate: 1.0 },
                    clock_hz: None,
                };
                let report = record::play(mcap, &options, &record::SystemClock, &mut sink)?;
                ensure!(report.played as usize > want.len(), "{report:?}");
                let mut got = BTreeMap::new();
                let t0 = Instant::now();
                while !want.keys().all(|k| got.contains_key(k)) && t0.elapsed() < Duration::from_secs(30) {
                    if let Some(r) = block_on(with_timeout(Duration::from_millis(200), actions.recv())) {
                        let (a, _) = r?;
                        got.insert((a.episode, a.step), a.action);
                    }
                }
                // Keep the player's writer alive until everything came back.
                drop(sink);
                Ok(got)
            });
            got
        };
        let r = run();
        nodes.trigger();
        let stats = policy.join().map_err(|_| anyhow::anyhow!("policy node panicked"))??;
        let got = r?;
        ensure!(stats.actions_published as usize >= want.len(), "{stats:?}");
        Ok(got)
    })
}

#[test]
fn replaying_a_recording_into_the_policy_node_reproduces_its_actions() -> Result<()> {
    std::env::set_var("ROS_DOMAIN_ID", DOMAIN.to_string());
    let dir = tempfile::tempdir()?;
    let w = weights(dir.path())?;
    let mcap = dir.path().join("episode.mcap");
    record_episode(&mcap, &w)?;
    let (obs, mut acts) = recorded(&mcap)?;
    // The last episode whole: steps 0..=500 observed, 0..500 answered.
    let ep = acts.keys().last().context("no recorded action")?.0;
    for step in 0..=MAX_STEPS {
        ensure!(obs.contains_key(&(ep, step)), "observation of step {step} not recorded");
        if step < MAX_STEPS {
            ensure!(acts.contains_key(&(ep, step)), "action of step {step} not recorded");
        }
    }
    // Warm-up actions whose observation the recorder missed cannot be replayed.
    acts.retain(|k, _| obs.contains_key(k));
    let replayed = replay(&mcap, &w, &acts)?;
    let mut differ = Vec::new();
    for (k, a) in &acts {
        match replayed.get(k) {
            Some(b) if b == a => {}
            Some(b) => differ.push(format!("{k:?}: recorded {a:?}, replayed {b:?}")),
            None => differ.push(format!("{k:?}: no action on replay")),
        }
    }
    ensure!(
        differ.is_empty(),
        "{} of {} actions not reproduced: {:?}",
        differ.len(),
        acts.len(),
        &differ[..differ.len().min(5)]
    );
    println!("{} recorded actions reproduced exactly", acts.len());
    Ok(())
}
