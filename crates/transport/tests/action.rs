//! ROS 2 actions between two nodes of this process on DDS domain 66 (the
//! tests take turns: they share the domain):
//! - goals: an accepted goal streams feedback in order, then its result; a
//!   rejected goal comes back rejected with nothing executed; goals in
//!   sequence on one server/client all complete; a result requested before
//!   the goal ends is answered when it ends, and again afterwards; cancel;
//! - the names and DDS types on the wire are the ROS 2 ones (as a plain DDS
//!   participant discovers them), with a remapped client in another namespace;
//! - the same under the Enhanced service mapping.

#![allow(clippy::unwrap_used)] // tests may unwrap

use crl_msgs::crl_msgs::action::{TrainTask_Feedback as Fb, TrainTask_Goal as Goal, TrainTask_Result as Res};
use futures::executor::block_on;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use transport::node::with_timeout;
use transport::{names, ActionClient, ClientGoal, GoalEndStatus, Node, RosArgs};

const DOMAIN: u16 = 66;
/// Discovery and replies on a loaded 2-core machine: generous, never reached when things work.
const WAIT: Duration = Duration::from_secs(20);
const STEP: Duration = Duration::from_millis(20);

/// The tests share domain 66, so they run one at a time.
static SERIAL: Mutex<()> = Mutex::new(());

fn init_logs() {
    let _ = tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_test_writer()
        .try_init();
}

fn args(s: &str) -> RosArgs {
    RosArgs::parse(s.split_whitespace()).unwrap()
}

fn goal(task: &str, budget_steps: u64, seed: u64) -> Goal {
    Goal { task: task.into(), budget_steps, seed }
}

/// What the server did, for the client side to check.
type Log = Arc<Mutex<Vec<String>>>;

/// A learner-like server: rejects `budget_steps == 0`, else publishes one
/// feedback per step (`STEP` apart) and succeeds, or stops early and ends
/// CANCELED once a cancel is requested.
fn serve(args: RosArgs, stop: Arc<AtomicBool>, log: Log) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let mut node = Node::new("learner_node", &args, Some(DOMAIN)).unwrap();
        let server = node.action_server::<Goal, Res, Fb>(names::LEARNER_TRAIN_TASK).unwrap();
        while !stop.load(Ordering::Relaxed) {
            let Some(new) = block_on(with_timeout(Duration::from_millis(100), server.next_goal())) else { continue };
            let new = new.unwrap();
            let g = new.goal().clone();
            if g.budget_steps == 0 {
                log.lock().unwrap().push(format!("rejected {}", g.task));
                new.reject().unwrap();
                continue;
            }
            let active = new.accept().unwrap();
            log.lock().unwrap().push(format!("executing {}", g.task));
            let mut steps = 0;
            while steps < g.budget_steps && !active.cancel_requested() {
                steps += 1;
                active
                    .publish_feedback(Fb {
                        steps,
                        steps_per_sec: 50.0,
                        success_rate: steps as f64 / g.budget_steps as f64,
                        episodic_return: 10.0 * steps as f64,
                    })
                    .unwrap();
                std::thread::sleep(STEP);
            }
            let result = Res {
                ok: steps == g.budget_steps,
                message: format!("{} seed {}", g.task, g.seed),
                steps,
                final_success_rate: 0.75,
                ..Default::default()
            };
            if active.cancel_requested() {
                log.lock().unwrap().push(format!("canceled {} at {steps}", g.task));
                active.canceled(result).unwrap();
            } else {
                log.lock().unwrap().push(format!("succeeded {}", g.task));
                active.succeed(result).unwrap();
            }
        }
        assert_eq!(server.malformed(), 0);
    })
}

/// Feedback of `goal` until the one for step `last` (or `WAIT` without any).
async fn feedback_until(client: &ActionClient<Goal, Res, Fb>, goal: &ClientGoal, last: u64) -> Vec<Fb> {
    let mut out = Vec::new();
    while let Some(f) = client.feedback(goal, WAIT).await.unwrap() {
        let done = f.steps == last;
        out.push(f);
        if done {
            break;
        }
    }
    out
}

fn assert_in_order(fb: &[Fb], last: u64) {
    assert!(fb.len() >= 3, "at least 3 feedback messages, got {}", fb.len());
    assert!(
        fb.windows(2).all(|w| w[0].steps < w[1].steps),
        "in order: {:?}",
        fb.iter().map(|f| f.steps).collect::<Vec<_>>()
    );
    let f = fb.last().unwrap();
    assert_eq!((f.steps, f.success_rate, f.episodic_return), (last, 1.0, 10.0 * last as f64));
}

/// A plain DDS participant's view of the graph: (topic, type) of every writer and reader.
fn wire_endpoints(dp: &transport::ros2_client::dds::rustdds::DomainParticipant) -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = dp
        .discovered_writers()
        .iter()
        .map(|w| (w.publication_topic_data.topic_name.clone(), w.publication_topic_data.type_name.clone()))
        .collect();
    v.extend(
        dp.discovered_readers()
            .iter()
            .map(|r| (r.subscription_topic_data.topic_name().clone(), r.subscription_topic_data.type_name().clone())),
    );
    v
}

#[test]
fn goals_feedback_results_rejection_and_cancel() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    init_logs();
    let t0 = Instant::now();
    let dp = transport::ros2_client::dds::rustdds::DomainParticipant::new(DOMAIN).unwrap();
    let (stop, log): (Arc<AtomicBool>, Log) = Default::default();
    let server = serve(RosArgs::default(), stop.clone(), log.clone());
    // The client lives elsewhere and reaches the learner's action through a remap.
    let mut node = Node::new(
        "coordinator_node",
        &args("--ros-args -r __ns:=/ops -r learner/train_task:=/crl/learner/train_task"),
        Some(DOMAIN),
    )
    .unwrap();
    let client = node.action_client::<Goal, Res, Fb>(names::LEARNER_TRAIN_TASK).unwrap();
    assert_eq!(client.action(), "/crl/learner/train_task");
    client.wait_ready(&mut node, WAIT).unwrap();

    block_on(async {
        // (a) Accepted: feedback in order, then the result with the goal's values.
        let g = client.send_goal(goal("push", 5, 7), WAIT).await.unwrap().expect("accepted");
        let fb = feedback_until(&client, &g, 5).await;
        assert_in_order(&fb, 5);
        let r = client.result(&g, WAIT).await.unwrap();
        assert_eq!(r.status, GoalEndStatus::Succeeded);
        assert_eq!(
            r.result,
            Res { ok: true, message: "push seed 7".into(), steps: 5, final_success_rate: 0.75, ..Default::default() }
        );
        // Asked again after the end: the server kept it.
        assert_eq!(client.result(&g, WAIT).await.unwrap(), r);
        // Cancelling an ended goal is refused.
        assert!(!client.cancel(&g, WAIT).await.unwrap());

        // (b) Rejected: nothing executed, no result.
        let rejected = client.send_goal(goal("reach", 0, 1), WAIT).await.unwrap().expect_err("rejected");
        assert_eq!(rejected.action, "/crl/learner/train_task");
        assert!(rejected.to_string().contains("rejected"), "{rejected}");

        // (c) Two more goals in sequence; the first asks for its result before it ends.
        let g1 = client.send_goal(goal("door-open", 8, 11), WAIT).await.unwrap().expect("accepted");
        let (r1, fb1) = futures::join!(client.result(&g1, WAIT), feedback_until(&client, &g1, 8));
        let r1 = r1.unwrap();
        assert_in_order(&fb1, 8);
        assert_eq!(
            (r1.status, r1.result.steps, r1.result.message.as_str()),
            (GoalEndStatus::Succeeded, 8, "door-open seed 11")
        );
        let g2 = client.send_goal(goal("drawer-close", 3, 12), WAIT).await.unwrap().expect("accepted");
        assert_ne!(g1.id(), g2.id());
        let r2 = client.result(&g2, WAIT).await.unwrap();
        assert_eq!((r2.status, r2.result.steps, r2.result.ok), (GoalEndStatus::Succeeded, 3, true));
        assert_in_order(&feedback_until(&client, &g2, 3).await, 3);

        // (d) Cancel: a long goal stops early and ends CANCELED.
        let long = client.send_goal(goal("window-open", 100_000, 13), WAIT).await.unwrap().expect("accepted");
        let first = client.feedback(&long, WAIT).await.unwrap().expect("feedback before cancel");
        assert!(client.cancel(&long, WAIT).await.unwrap(), "the server accepts the cancel");
        let r = client.result(&long, WAIT).await.unwrap();
        assert_eq!(r.status, GoalEndStatus::Canceled);
        assert!(!r.result.ok && r.result.steps >= first.steps && r.result.steps < 100_000, "{:?}", r.result);
    });
    assert_eq!(client.malformed(), 0);

    // The names and types on the wire, as a plain DDS participant sees them.
    let want = [
        ("rq/crl/learner/train_task/_action/send_goalRequest", "crl_msgs::action::dds_::TrainTask_SendGoal_Request_"),
        ("rr/crl/learner/train_task/_action/send_goalReply", "crl_msgs::action::dds_::TrainTask_SendGoal_Response_"),
        ("rq/crl/learner/train_task/_action/get_resultRequest", "crl_msgs::action::dds_::TrainTask_GetResult_Request_"),
        ("rr/crl/learner/train_task/_action/get_resultReply", "crl_msgs::action::dds_::TrainTask_GetResult_Response_"),
        ("rq/crl/learner/train_task/_action/cancel_goalRequest", "action_msgs::srv::dds_::CancelGoal_Request_"),
        ("rr/crl/learner/train_task/_action/cancel_goalReply", "action_msgs::srv::dds_::CancelGoal_Response_"),
        ("rt/crl/learner/train_task/_action/feedback", "crl_msgs::action::dds_::TrainTask_FeedbackMessage_"),
        ("rt/crl/learner/train_task/_action/status", "action_msgs::msg::dds_::GoalStatusArray_"),
    ];
    let deadline = Instant::now() + WAIT;
    loop {
        let seen = wire_endpoints(&dp);
        let missing: Vec<_> =
            want.iter().filter(|(t, ty)| !seen.iter().any(|(st, sty)| st == t && sty == ty)).collect();
        if missing.is_empty() {
            break;
        }
        let ours: Vec<_> = seen.iter().filter(|(t, _)| t.contains("_action")).collect();
        assert!(Instant::now() < deadline, "missing on the wire: {missing:?}; seen: {ours:?}");
        std::thread::sleep(Duration::from_millis(100));
    }

    stop.store(true, Ordering::Relaxed);
    server.join().unwrap();
    let log = log.lock().unwrap().clone();
    assert_eq!(
        log[..log.len().min(8)],
        [
            "executing push",
            "succeeded push",
            "rejected reach",
            "executing door-open",
            "succeeded door-open",
            "executing drawer-close",
            "succeeded drawer-close",
            "executing window-open",
        ]
    );
    assert_eq!(log.len(), 9, "{log:?}");
    assert!(log[8].starts_with("canceled window-open at "), "{log:?}");
    eprintln!("action test took {:.1} s", t0.elapsed().as_secs_f64());
}

#[test]
fn enhanced_service_mapping() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    init_logs();
    let a = "--ros-args -r __ns:=/enh -p service_mapping:=enhanced";
    let (stop, log): (Arc<AtomicBool>, Log) = Default::default();
    let server = serve(args(a), stop.clone(), log.clone());
    let mut node = Node::new("coordinator_node", &args(a), Some(DOMAIN)).unwrap();
    assert_eq!(node.service_mapping(), transport::ServiceMapping::Enhanced);
    let client = node.action_client::<Goal, Res, Fb>(names::LEARNER_TRAIN_TASK).unwrap();
    assert_eq!(client.action(), "/enh/learner/train_task");
    client.wait_ready(&mut node, WAIT).unwrap();
    block_on(async {
        let g = client.send_goal(goal("push", 4, 3), WAIT).await.unwrap().expect("accepted");
        assert_in_order(&feedback_until(&client, &g, 4).await, 4);
        let r = client.result(&g, WAIT).await.unwrap();
        assert_eq!((r.status, r.result.steps), (GoalEndStatus::Succeeded, 4));
        assert!(client.send_goal(goal("push", 0, 3), WAIT).await.unwrap().is_err(), "rejected");
    });
    stop.store(true, Ordering::Relaxed);
    server.join().unwrap();
    assert_eq!(*log.lock().unwrap(), ["executing push", "succeeded push", "rejected push"]);
}
