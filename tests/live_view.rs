//! The live view (foxglove_node) from an independent Foxglove WebSocket
//! client: Python `websockets` speaking `foxglove.websocket.v1`, decoding
//! each message with mcap-ros2-support's CDR decoder built from the schema
//! the server advertised (what Foxglove does with a ROS 2 channel)
//! (`tests/python/foxglove_client.py`).
//!
//! A feeder node publishes progress messages and `/clock` over DDS with
//! values the test knows; the client must see them decoded field by field,
//! in order, stamped with the simulated time, with Time messages, and every
//! refusal of a read-only server answered. Domain 198.

use anyhow::{Context, Result};
use crl_msgs::builtin_interfaces::msg::Time;
use crl_msgs::crl_msgs::msg::Progress;
use crl_msgs::rosgraph_msgs::msg::Clock;
use crl_msgs::std_msgs::msg::Header;
use crl_tests::{json_lines, run_python, Stop};
use serde_json::json;
use std::time::Duration;
use transport::qos::QosClass;
use transport::runtime::Shutdown;
use transport::{names, Node, RosArgs};

const DOMAIN: u16 = 198;

/// The `i`-th progress message: every field derived from `i`.
fn progress(i: u64) -> Progress {
    Progress {
        header: Header { stamp: Time { sec: i as i32, nanosec: 5 }, frame_id: "f".into() },
        node: "/crl/learner".into(),
        task: "reach".into(),
        steps: 1000 * i,
        budget_steps: 1_000_000,
        steps_per_sec: 1500.5,
        success_rate: i as f64 / 100.0,
        episodic_return: -(i as f64),
        metric_names: vec!["losses/qf1_loss".into()],
        metric_values: vec![0.25 * i as f64],
    }
}

/// Simulated time at step `i`: 12.5 ms per env step, as Meta-World's.
fn sim_nanos(i: u64) -> u64 {
    1_000_000_000 + i * 12_500_000
}

/// Publishes `/clock` then a progress message every 10 ms until `stop`.
fn feed(stop: &Shutdown) -> Result<u64> {
    let mut node = Node::new("feeder", &RosArgs::default(), Some(DOMAIN))?;
    let progress_pub =
        node.publisher::<Progress>(names::LEARNER_PROGRESS, QosClass::for_type("crl_msgs/msg/Progress").offered())?;
    let clock_pub = node.publisher::<Clock>(names::CLOCK, QosClass::for_type("rosgraph_msgs/msg/Clock").offered())?;
    let mut i = 0;
    while !stop.is_set() {
        let t = sim_nanos(i);
        clock_pub
            .publish(Clock { clock: Time { sec: (t / 1_000_000_000) as i32, nanosec: (t % 1_000_000_000) as u32 } })?;
        progress_pub.publish(progress(i))?;
        i += 1;
        std::thread::sleep(Duration::from_millis(10));
    }
    Ok(i)
}

#[test]
fn a_python_foxglove_client_decodes_the_graphs_topics_from_their_advertised_schemas() -> Result<()> {
    let shutdown = Shutdown::new();
    let stop = Stop(shutdown.clone());
    let args = RosArgs::parse([
        "--ros-args",
        "-p",
        "port:=0",
        "-p",
        "address:=127.0.0.1",
        "-p",
        "use_sim_time:=true",
        "-p",
        "topics:=[learner/progress, /clock, sim/observation]",
    ])?;
    let view = foxglove_node::spawn(args, shutdown.clone(), Some(DOMAIN))?;
    let feeder = {
        let s = shutdown.clone();
        std::thread::spawn(move || feed(&s))
    };
    let url = format!("ws://{}", view.address);
    let out =
        run_python("foxglove_client.py", &["--url", &url, "--topics", "/crl/learner/progress,/clock", "--count", "20"]);
    drop(stop);
    let published = feeder.join().map_err(|_| anyhow::anyhow!("feeder panicked"))??;
    let stats = view.thread.join().map_err(|_| anyhow::anyhow!("foxglove_node panicked"))??;
    let r = json_lines(&out?)?.pop().context("the client printed nothing")?;

    assert_eq!(r["no_subprotocol"], 400, "{r}");
    assert_eq!(r["subprotocol"], "foxglove.websocket.v1");
    assert_eq!(r["server_info"]["op"], "serverInfo");
    assert_eq!(r["server_info"]["capabilities"], json!(["time"]), "use_sim_time declares `time`");
    let channels = r["channels"].as_array().context("channels")?;
    let topics: Vec<&str> = channels.iter().filter_map(|c| c["topic"].as_str()).collect();
    assert_eq!(topics, ["/clock", "/crl/learner/progress", "/crl/sim/observation"], "what `topics` selected");
    for c in channels {
        assert_eq!((c["encoding"].as_str(), c["schemaEncoding"].as_str()), (Some("cdr"), Some("ros2msg")), "{c}");
    }

    // Progress, decoded from the advertised schema: consecutive messages, every field as published.
    let got = r["messages"]["/crl/learner/progress"].as_array().context("progress")?;
    assert_eq!(got.len(), 20, "{r}");
    let first = got[0]["steps"].as_u64().context("steps")? / 1000;
    for (k, m) in got.iter().enumerate() {
        let p = progress(first + k as u64);
        assert_eq!(m["steps"], p.steps, "message {k} (reliable: none missing, in order)");
        assert_eq!(m["header"]["stamp"]["sec"], p.header.stamp.sec);
        assert_eq!(m["header"]["frame_id"], "f");
        assert_eq!(m["task"], "reach");
        assert_eq!(m["success_rate"], p.success_rate);
        assert_eq!(m["episodic_return"], p.episodic_return);
        assert_eq!(m["metric_names"], json!(["losses/qf1_loss"]));
        assert_eq!(m["metric_values"], json!(p.metric_values));
    }
    // Simulated time: /clock decoded, Time messages on the same clock, and
    // receive stamps from it (never the wall clock, ~1.7e18 ns).
    let clocks = r["messages"]["/clock"].as_array().context("clock")?;
    assert_eq!(clocks.len(), 20);
    let clock_nanos = |c: &serde_json::Value| -> u64 {
        c["clock"]["sec"].as_u64().unwrap_or(0) * 1_000_000_000 + c["clock"]["nanosec"].as_u64().unwrap_or(0)
    };
    let ns: Vec<u64> = clocks.iter().map(clock_nanos).collect();
    assert!(ns.windows(2).all(|w| w[1] > w[0]), "{ns:?}");
    assert!(ns.iter().all(|t| (t - 1_000_000_000) % 12_500_000 == 0), "{ns:?}");
    let times: Vec<u64> = r["time_messages"].as_array().context("times")?.iter().filter_map(|t| t.as_u64()).collect();
    assert!(!times.is_empty() && times.iter().all(|t| (t - 1_000_000_000) % 12_500_000 == 0), "{times:?}");
    let stamps: Vec<u64> = r["receive_times"]["/crl/learner/progress"]
        .as_array()
        .context("stamps")?
        .iter()
        .filter_map(|t| t.as_u64())
        .collect();
    assert!(stamps.iter().all(|&t| t <= sim_nanos(published)), "sim-time stamps: {stamps:?}");

    // What a read-only server refuses, each with a Status error, the connection kept.
    for (k, word) in [
        ("unknown_channel", "no channel"),
        ("reused_id", "already in use"),
        ("client_advertise", "read-only"),
        ("client_publish", "read-only"),
        ("malformed", "malformed"),
    ] {
        assert_eq!(r[k]["level"], 2, "{k}: {}", r[k]);
        assert!(r[k]["message"].as_str().unwrap_or("").contains(word), "{k}: {}", r[k]);
    }
    assert_eq!(r["after_unsubscribe"], 0, "nothing after unsubscribing");

    assert_eq!(stats.server.clients, 1, "{stats:?}");
    assert_eq!(stats.server.refused, 1, "the client without the subprotocol: {stats:?}");
    assert_eq!(stats.server.client_errors, 5, "{stats:?}");
    assert_eq!(stats.malformed, 0);
    assert!(stats.server.messages_sent >= 40, "{stats:?}");
    Ok(())
}
