//! Interop of `transport` with an independent ROS 2 peer: Python Cyclone DDS
//! (`tests/python/ros2_dds_peer.py`, its IDL types written from the .msg/.srv
//! files with ROS 2 DDS naming). Each test uses its own DDS domain id so
//! parallel tests do not see each other.

use anyhow::{bail, Context, Result};
use crl_msgs::crl_msgs::{msg, srv};
use crl_tests::{json_lines, ref_venv, repo_root, run_python, Reap};
use futures::executor::block_on;
use futures::future::{self, Either};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use transport::node::with_timeout;
use transport::{names, qos, Node, RosArgs};

const PEER: &str = "ros2_dds_peer.py";

/// Starts the peer without waiting for it (for modes that run until killed).
fn spawn_peer(args: &[&str]) -> Result<Child> {
    let python = ref_venv().join("bin/python");
    if !python.exists() {
        bail!("{} not found: run `scripts/setup.sh ref` to create the reference venv", python.display());
    }
    Command::new(&python)
        .arg(repo_root().join("tests/python").join(PEER))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .with_context(|| format!("starting {PEER}"))
}

fn known_values(o: &serde_json::Value) {
    assert_eq!(o["task"], "push");
    assert_eq!((o["episode"].as_u64(), o["step"].as_u64()), (Some(3), Some(17)));
    let obs = crl_tests::floats(&o["observation"]);
    assert_eq!(obs, (0..39).map(|i| 0.25 * f64::from(i)).collect::<Vec<_>>());
    assert_eq!(o["reward"].as_f64(), Some(-1.5));
    assert_eq!(
        (o["success"].as_bool(), o["truncated"].as_bool(), o["terminated"].as_bool()),
        (Some(true), Some(false), Some(false))
    );
}

fn known_observation() -> msg::Observation {
    let mut o = msg::Observation {
        task: "push".into(),
        episode: 3,
        step: 17,
        observation: (0..39).map(|i| 0.25 * f64::from(i)).collect(),
        reward: -1.5,
        success: true,
        truncated: false,
        terminated: false,
        ..Default::default()
    };
    o.header.stamp.sec = 12;
    o.header.stamp.nanosec = 345;
    o.header.frame_id = "world".into();
    o
}

#[test]
fn python_cyclonedds_receives_a_rust_observation() -> Result<()> {
    let domain = 81;
    let mut node = Node::new("sim_node", &RosArgs::default(), Some(domain))?;
    let publisher = node.publisher::<msg::Observation>(names::SIM_OBSERVATION, qos::control())?;
    assert_eq!(publisher.topic(), "rt/crl/sim/observation");
    let mut peer = Reap(spawn_peer(&["recv-observation", "--domain", &domain.to_string(), "--timeout", "30"])?);
    // Volatile topic: publish until the peer has one.
    let deadline = Instant::now() + Duration::from_secs(40);
    let status = loop {
        if let Some(status) = peer.0.try_wait()? {
            break status;
        }
        if Instant::now() > deadline {
            bail!("peer did not finish");
        }
        publisher.publish(known_observation())?;
        std::thread::sleep(Duration::from_millis(100));
    };
    let out = std::io::read_to_string(peer.0.stdout.take().context("stdout")?)?;
    let err = std::io::read_to_string(peer.0.stderr.take().context("stderr")?)?;
    assert!(status.success(), "peer failed: {err}");
    let lines = json_lines(&out)?;
    let o = &lines[0];
    known_values(o);
    assert_eq!(o["stamp"], serde_json::json!([12, 345]));
    assert_eq!(o["frame_id"], "world");
    Ok(())
}

#[test]
fn rust_receives_a_python_cyclonedds_observation() -> Result<()> {
    let domain = 82;
    let mut node = Node::new("policy_node", &RosArgs::default(), Some(domain))?;
    let sub = node.subscription::<msg::Observation>(names::SIM_OBSERVATION, qos::control())?;
    let _peer = Reap(spawn_peer(&["send-observation", "--domain", &domain.to_string(), "--timeout", "40"])?);
    let (got, _) = block_on(with_timeout(Duration::from_secs(30), sub.recv()))
        .context("no observation from the peer in 30 s")??;
    assert_eq!(got, known_observation());
    assert_eq!(sub.malformed(), 0);
    Ok(())
}

#[test]
fn python_cyclonedds_calls_a_rust_service_with_rmw_cyclonedds_headers() -> Result<()> {
    let domain = 83;
    // Default mapping is Cyclone; say it anyway, as a launch file would.
    let args = RosArgs::parse(["--ros-args", "-p", "service_mapping:=cyclone"])?;
    let mut node = Node::new("sim_node", &args, Some(domain))?;
    let server = node.server::<srv::SwitchTask_Request, srv::SwitchTask_Response>(names::SIM_SWITCH_TASK)?;
    let (stop_tx, stop_rx) = futures::channel::oneshot::channel::<()>();
    let serving = std::thread::spawn(move || {
        block_on(async {
            let serve = std::pin::pin!(server.serve(|req| srv::SwitchTask_Response {
                ok: req.task == "reach" && req.reset_networks,
                message: format!("switched to {} goal {:?}", req.task, req.goal),
                known_tasks: vec!["push".into(), "reach".into()],
            }));
            match future::select(serve, stop_rx).await {
                Either::Left((r, _)) => r.map(|()| 0),
                Either::Right(_) => Ok(server.malformed()),
            }
        })
    });
    let out = run_python(PEER, &["call-switch-task", "--domain", &domain.to_string(), "--timeout", "30"]);
    let _ = stop_tx.send(());
    let malformed = serving.join().map_err(|_| anyhow::anyhow!("server panicked"))??;
    let lines = json_lines(&out?)?;
    let r = &lines[0];
    assert_eq!(r["ok"], true, "{r}");
    assert_eq!(r["message"], "switched to reach goal [0.1, -0.2, 0.3]");
    assert_eq!(r["known_tasks"], serde_json::json!(["push", "reach"]));
    assert_eq!(malformed, 0);
    Ok(())
}

#[test]
fn malformed_python_samples_are_counted_and_the_subscriber_keeps_going() -> Result<()> {
    let domain = 85;
    let mut node = Node::new("policy_node", &RosArgs::default(), Some(domain))?;
    let sub = node.subscription::<msg::Observation>(names::SIM_OBSERVATION, qos::control())?;
    let mut peer = Reap(spawn_peer(&["send-malformed", "--domain", &domain.to_string(), "--timeout", "30"])?);
    let deadline = Instant::now() + Duration::from_secs(30);
    while sub.malformed() < 3 && Instant::now() < deadline {
        assert!(sub.try_recv()?.is_none(), "a malformed sample decoded");
        std::thread::sleep(Duration::from_millis(20));
    }
    drop(peer.0.stdin.take()); // tells the peer to stop
    let status = peer.0.wait()?;
    let out = std::io::read_to_string(peer.0.stdout.take().context("stdout")?)?;
    let err = std::io::read_to_string(peer.0.stderr.take().context("stderr")?)?;
    assert!(status.success(), "peer failed: {err}");
    let sent = json_lines(&out)?.last().context("no output")?["sent"].as_u64().context("sent")?;
    assert!(sub.malformed() >= 3, "only {} of {sent} malformed samples counted", sub.malformed());
    // Drain what was in flight, then the count must not move any more.
    std::thread::sleep(Duration::from_millis(300));
    assert!(sub.try_recv()?.is_none());
    let counted = sub.malformed();
    assert!(counted <= sent, "counted {counted} of {sent}");
    // Still alive: a well-formed sample from another participant arrives.
    let mut driver = Node::new("sim_node", &RosArgs::default(), Some(domain))?;
    let publisher = driver.publisher::<msg::Observation>(names::SIM_OBSERVATION, qos::control())?;
    block_on(async {
        with_timeout(Duration::from_secs(20), publisher.wait_for_subscription(&driver)).await.context("no match")?;
        publisher.publish(known_observation())?;
        let (got, _) = with_timeout(Duration::from_secs(10), sub.recv())
            .await
            .context("no good sample after malformed ones")??;
        assert_eq!(got, known_observation());
        Ok::<_, anyhow::Error>(())
    })?;
    assert_eq!(sub.malformed(), counted, "the good sample is not counted as malformed");
    Ok(())
}
