//! Interop of `transport`'s ROS 2 action server with an independent ROS 2
//! action client: `tests/python/action_peer.py`, written directly on Python
//! Cyclone DDS as rclpy over rmw_cyclonedds puts an action client on the wire
//! (hand-written IDL types, `rq/`/`rr/`/`rt/` names, rmw_cyclonedds' request
//! header). The server here is `learner/train_task` (crl_msgs/action/TrainTask)
//! on DDS domain 89 of its own.

#![allow(clippy::unwrap_used)] // tests may unwrap

use anyhow::{Context, Result};
use crl_msgs::crl_msgs::action::{TrainTask_Feedback as Fb, TrainTask_Goal as Goal, TrainTask_Result as Res};
use crl_tests::{json_lines, run_python};
use futures::executor::block_on;
use serde_json::json;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use transport::node::with_timeout;
use transport::{names, Node, RosArgs};

const DOMAIN: u16 = 89;
const STEP: Duration = Duration::from_millis(20);

/// What the Rust server returns for a goal: it echoes the goal.
fn result_for(g: &Goal) -> Res {
    Res {
        ok: true,
        message: format!("{} seed {}", g.task, g.seed),
        steps: g.budget_steps,
        final_success_rate: 0.5,
        steps_per_sec: 123.0,
        online_transfer_id: "t-1".into(),
        distill_transfer_id: String::new(),
    }
}

fn feedback_for(step: u64, budget: u64) -> Fb {
    Fb {
        steps: step,
        steps_per_sec: 50.0,
        success_rate: step as f64 / budget as f64,
        episodic_return: 10.0 * step as f64,
    }
}

/// The learner-like server: rejects `budget_steps == 0`, else one feedback
/// per step (`STEP` apart, steps 1..=budget), then succeeds with
/// [`result_for`]. Logs what it did and the goal ids it saw.
fn serve(stop: Arc<AtomicBool>, log: Arc<Mutex<Vec<String>>>) -> std::thread::JoinHandle<u64> {
    std::thread::spawn(move || {
        let mut node = Node::new("learner_node", &RosArgs::default(), Some(DOMAIN)).unwrap();
        let server = node.action_server::<Goal, Res, Fb>(names::LEARNER_TRAIN_TASK).unwrap();
        assert_eq!(server.action(), "/crl/learner/train_task");
        while !stop.load(Ordering::Relaxed) {
            let Some(new) = block_on(with_timeout(Duration::from_millis(100), server.next_goal())) else { continue };
            let new = new.unwrap();
            let g = new.goal().clone();
            let id = format!("{:?}", new.id());
            if g.budget_steps == 0 {
                log.lock().unwrap().push(format!("rejected {id} {}", g.task));
                new.reject().unwrap();
                continue;
            }
            let active = new.accept().unwrap();
            log.lock().unwrap().push(format!("executing {id} {} {} {}", g.task, g.budget_steps, g.seed));
            for step in 1..=g.budget_steps {
                std::thread::sleep(STEP);
                active.publish_feedback(feedback_for(step, g.budget_steps)).unwrap();
            }
            active.succeed(result_for(&g)).unwrap();
            log.lock().unwrap().push(format!("succeeded {id}"));
        }
        server.malformed()
    })
}

fn now_sec() -> i64 {
    i64::try_from(SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_secs()).unwrap()
}

#[test]
fn rmw_cyclonedds_style_action_client_drives_the_rust_action_server() -> Result<()> {
    let t0 = Instant::now();
    let (stop, log) = (Arc::new(AtomicBool::new(false)), Arc::new(Mutex::new(Vec::new())));
    let server = serve(stop.clone(), log.clone());
    let out = run_python("action_peer.py", &["--domain", &DOMAIN.to_string(), "--timeout", "20"]);
    stop.store(true, Ordering::Relaxed);
    let malformed = server.join().map_err(|_| anyhow::anyhow!("server thread panicked"))?;
    let log = log.lock().unwrap().clone();
    let out = out.with_context(|| format!("server log: {log:?}"))?;
    let lines = json_lines(&out)?;
    assert_eq!(lines.len(), 2, "{out}");
    let (a, b) = (&lines[0], &lines[1]);
    eprintln!("peer: {a}\npeer: {b}\nserver: {log:?}");

    // (a) Accepted, with the server's clock as the acceptance stamp.
    let id_a = a["goal_id"].as_str().context("goal_id")?;
    assert_eq!(a["accepted"], true, "{a}");
    let stamp_sec = a["stamp"][0].as_i64().context("stamp")?;
    assert!((stamp_sec - now_sec()).abs() < 120, "acceptance stamp {stamp_sec} is not now");
    // The server saw the peer's goal id (same 16 bytes, same order) and goal fields.
    assert_eq!(log[0], format!("executing {id_a} push 5 7"), "{log:?}");
    // Feedback of its goal, all of it, in order, with the fields the server sent.
    assert_eq!(a["feedback_steps"], json!([1, 2, 3, 4, 5]), "{a}");
    for (i, f) in a["feedback"].as_array().context("feedback")?.iter().enumerate() {
        let want = feedback_for(i as u64 + 1, 5);
        assert_eq!(
            (
                f["steps"].as_u64(),
                f["steps_per_sec"].as_f64(),
                f["success_rate"].as_f64(),
                f["episodic_return"].as_f64()
            ),
            (Some(want.steps), Some(want.steps_per_sec), Some(want.success_rate), Some(want.episodic_return)),
            "{f}"
        );
    }
    assert_eq!(a["other_feedback"], 0, "{a}");
    // get_result: SUCCEEDED (action_msgs/GoalStatus 4) with the server's result.
    assert_eq!(a["status"], 4, "{a}");
    let want = result_for(&Goal { task: "push".into(), budget_steps: 5, seed: 7 });
    assert_eq!(
        a["result"],
        json!({
            "ok": want.ok, "message": want.message, "steps": want.steps,
            "final_success_rate": want.final_success_rate, "steps_per_sec": want.steps_per_sec,
            "online_transfer_id": want.online_transfer_id, "distill_transfer_id": want.distill_transfer_id,
        }),
        "{a}"
    );
    assert_eq!(a["result"]["message"], "push seed 7");
    // ... and SUCCEEDED on the status topic.
    assert_eq!(a["status_topic"], 4, "{a}");
    assert_eq!(log[1], format!("succeeded {id_a}"), "{log:?}");

    // (b) budget 0: rejected, nothing executed; get_result for it: UNKNOWN (0), default result.
    let id_b = b["goal_id"].as_str().context("goal_id")?;
    assert_ne!(id_a, id_b);
    assert_eq!(b["accepted"], false, "{b}");
    assert_eq!(log[2], format!("rejected {id_b} reach"), "{log:?}");
    assert_eq!(log.len(), 3, "{log:?}");
    assert_eq!(b["status"], 0, "{b}");
    assert_eq!(b["result"]["ok"], false, "{b}");
    assert_eq!(b["result"]["steps"], 0, "{b}");

    assert_eq!(malformed, 0, "the server dropped undecodable requests");
    let took = t0.elapsed();
    eprintln!("action interop took {:.1} s", took.as_secs_f64());
    assert!(took < Duration::from_secs(30), "took {took:?}");
    Ok(())
}
