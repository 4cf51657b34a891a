//! Simulated time (DDS domain 71): the sim node publishes `/clock`
//! (rosgraph_msgs/Clock) after every env step, 5 x 2.5 ms of simulated time
//! per step (a step of the batched slots counts once), and with
//! `use_sim_time:=true` stamps its observations with it; another node with
//! `use_sim_time:=true` stamps with the latest `/clock` it received.

mod common;
use common::{engage_and_reset, recv};
use std::time::{Duration, Instant};

use crl_msgs::crl_msgs::msg::{Action, ActionBatch, Observation, ObservationBatch};
use crl_msgs::crl_msgs::srv::{
    Engage_Request, Engage_Response, ResetBatch_Request, ResetBatch_Response, Reset_Request, Reset_Response,
};
use crl_msgs::rosgraph_msgs::msg::Clock as ClockMsg;
use transport::clock::nanos;
use transport::runtime::Shutdown;
use transport::{names, qos, Node, RosArgs};

const DOMAIN: u16 = 71;
const STEP: u64 = 12_500_000;

#[test]
fn the_simulator_publishes_clock_and_sim_time_nodes_stamp_with_it() {
    std::env::set_var("ROS_DOMAIN_ID", DOMAIN.to_string());
    let shutdown = Shutdown::new();
    let mut node = Node::new("clock_test", &RosArgs::default(), Some(DOMAIN)).expect("node");
    assert!(!node.clock().is_sim(), "wall time unless use_sim_time");
    let sim_args = RosArgs::parse(["--ros-args", "-p", "use_sim_time:=true"]).expect("args");
    let listener = Node::new("clock_listener", &sim_args, Some(DOMAIN)).expect("node");
    let listener_clock = listener.clock();
    assert!(listener_clock.is_sim() && nanos(&listener_clock.now()) == 0, "sim time starts at 0");
    let me = node.fully_qualified_name();
    let reset = node.client::<Reset_Request, Reset_Response>(names::SIM_RESET).expect("client");
    let reset_batch = node.client::<ResetBatch_Request, ResetBatch_Response>(names::SIM_RESET_BATCH).expect("client");
    let engage = node.client::<Engage_Request, Engage_Response>(names::SIM_ENGAGE).expect("client");
    let act = node.publisher::<Action>(names::SIM_ACTION, qos::control()).expect("pub");
    let act_batch = node.publisher::<ActionBatch>(names::SIM_ACTION_BATCH, qos::control()).expect("pub");
    let obs = node.subscription::<Observation>(names::SIM_OBSERVATION, qos::control()).expect("sub");
    let obs_batch = node.subscription::<ObservationBatch>(names::SIM_OBSERVATION_BATCH, qos::control()).expect("sub");
    let clock = node.subscription::<ClockMsg>(names::CLOCK, qos::sensor_data()).expect("sub");
    std::thread::scope(|s| {
        // Stops the sim thread when an assertion fails (the scope would wait forever).
        let _stop = shutdown.trigger_on_drop();
        let sd = shutdown.clone();
        let args = RosArgs::parse(["--ros-args", "-p", "task:=reach", "-p", "use_sim_time:=true"]).expect("args");
        let sim = s.spawn(move || sim_node::run(&args, &sd));
        let first = engage_and_reset(&node, &engage, &reset, &clock);
        assert_eq!(nanos(&first.header.stamp), 0, "no step yet: simulated time 0");
        let mut o = first;
        for k in 1..=4u64 {
            let a = Action {
                header: Default::default(),
                episode: o.episode,
                step: o.step,
                action: vec![0.1, 0.0, 0.0, 0.0],
                source: me.clone(),
            };
            act.publish(a).expect("publish");
            let ep = o.episode;
            o = recv(&obs, "observation", |m| m.episode == ep && m.step as u64 == k);
            assert_eq!(nanos(&o.header.stamp), k * STEP, "observation {k} stamped with simulated time");
            let c = recv(&clock, "/clock", |c| nanos(&c.clock) >= k * STEP);
            assert_eq!(nanos(&c.clock), k * STEP, "/clock after step {k}");
        }
        // Three slots stepped together: one step of simulated time.
        let r = reset_batch
            .call_idempotent(
                ResetBatch_Request { num_envs: 3, slots: vec![0, 1, 2], seeds: vec![] },
                Duration::from_secs(5),
                3,
            )
            .expect("reset_batch");
        assert!(r.ok, "{r:?}");
        let first = recv(&obs_batch, "observation batch", |m| m.batch == r.batch);
        act_batch
            .publish(ActionBatch {
                header: Default::default(),
                batch: first.batch,
                slots: vec![0, 1, 2],
                actions: vec![0.0; 12],
                source: me.clone(),
            })
            .expect("publish");
        let b = recv(&obs_batch, "stepped batch", |m| m.batch == first.batch.wrapping_add(1));
        assert_eq!(nanos(&b.header.stamp), 5 * STEP);
        assert_eq!(nanos(&recv(&clock, "/clock", |c| nanos(&c.clock) >= 5 * STEP).clock), 5 * STEP);
        // The listener's clock followed /clock.
        let t0 = Instant::now();
        while nanos(&listener_clock.now()) < 5 * STEP {
            assert!(t0.elapsed() < Duration::from_secs(10), "listener at {:?}", listener_clock.now());
            std::thread::sleep(Duration::from_millis(10));
        }
        assert_eq!(nanos(&listener_clock.now()), 5 * STEP);
        shutdown.trigger();
        sim.join().expect("sim thread").expect("sim ran");
    });
}
