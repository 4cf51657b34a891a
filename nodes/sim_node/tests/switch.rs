//! `sim/switch_task` on bad input (DDS domain 72): an unknown task, and goal
//! vectors of the wrong length, with NaN, or outside the task's goal box, are
//! refused with a clear message and change nothing (the current task and
//! goal keep serving: a reset gives the same first observation); a valid
//! explicit goal is taken.

use std::time::Duration;

use crl_msgs::crl_msgs::srv::{Reset_Request, Reset_Response, SwitchTask_Request, SwitchTask_Response};
use transport::runtime::Shutdown;
use transport::{names, Node, RosArgs};

const DOMAIN: u16 = 72;

#[test]
fn bad_task_switches_are_refused_and_change_nothing() {
    std::env::set_var("ROS_DOMAIN_ID", DOMAIN.to_string());
    let shutdown = Shutdown::new();
    let mut node = Node::new("switch_test", &RosArgs::default(), Some(DOMAIN)).expect("node");
    let switch = node.client::<SwitchTask_Request, SwitchTask_Response>(names::SIM_SWITCH_TASK).expect("client");
    let reset = node.client::<Reset_Request, Reset_Response>(names::SIM_RESET).expect("client");
    let stats = std::thread::scope(|s| {
        // Stops the sim thread when an assertion fails (the scope would wait forever).
        let _stop = shutdown.trigger_on_drop();
        let sd = shutdown.clone();
        let args = RosArgs::parse(["--ros-args", "-p", "task:=push"]).expect("args");
        let sim = s.spawn(move || sim_node::run(&args, &sd));
        switch.wait_ready(&node, Duration::from_secs(30)).expect("sim/switch_task matched");
        reset.wait_ready(&node, Duration::from_secs(30)).expect("sim/reset matched");
        let first = || {
            let r = reset.call_idempotent(Reset_Request { seed: 0 }, Duration::from_secs(5), 3).expect("reset");
            assert!(r.ok, "{r:?}");
            (r.observation.task, r.observation.observation)
        };
        let call = |task: &str, goal: Vec<f64>| {
            switch
                .call_idempotent(
                    SwitchTask_Request { task: task.into(), goal, reset_networks: false },
                    Duration::from_secs(5),
                    3,
                )
                .expect("switch_task answers")
        };
        let before = first();
        assert_eq!(before.0, "push");
        let spec = metaworld::make("reach").expect("reach").spec();
        let inside: Vec<f64> = spec.rand_low.iter().zip(spec.rand_high).map(|(l, h)| (l + h) / 2.0).collect();
        let mut nan = inside.clone();
        nan[1] = f64::NAN;
        let mut outside = inside.clone();
        outside[0] = spec.rand_high[0] + 1.0;
        let cases: [(&str, Vec<f64>, &str); 5] = [
            ("no-such-task", vec![], "unknown task"),
            ("reach", inside[..2].to_vec(), "goal"),
            ("reach", vec![0.0; inside.len() + 1], "goal"),
            ("reach", nan, "outside"),
            ("reach", outside, "outside"),
        ];
        for (task, goal, why) in cases {
            let r = call(task, goal.clone());
            assert!(!r.ok && r.message.contains(why), "{task} {goal:?}: {r:?}");
            assert_eq!(r.known_tasks.len(), 50, "the refusal lists the known tasks");
            assert_eq!(first(), before, "{task} {goal:?}: the task and goal did not change");
        }
        let r = call("reach", inside.clone());
        assert!(r.ok, "{r:?}");
        assert_eq!(first().0, "reach");
        shutdown.trigger();
        sim.join().expect("sim thread").expect("sim ran")
    });
    assert_eq!(stats.switches, 1, "{stats:?}");
}
