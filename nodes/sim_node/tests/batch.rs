//! The batched driver contract of the running sim node (DDS domain 97):
//! `sim/reset_batch` makes the slots and starts their episodes (their first
//! observations on the topic, past the size where RustDDS fragments),
//! `sim/action_batch` steps the listed slots together and is answered by one
//! `sim/observation_batch`; each slot is its own copy of the task (the same
//! actions give the same observations as the single-env contract's env);
//! a repeat of one of the last two batches gets the same answer; stale batches, bad slots,
//! NaN actions and other senders are dropped and counted.

use std::time::{Duration, Instant};

use crl_msgs::crl_msgs::msg::{ActionBatch, ObservationBatch};
use crl_msgs::crl_msgs::srv::{Engage_Request, Engage_Response, ResetBatch_Request, ResetBatch_Response};
use transport::runtime::Shutdown;
use transport::{names, qos, Node, RosArgs};

const DOMAIN: u16 = 97;

#[test]
fn batched_slots_step_together_and_bad_batches_are_dropped() {
    std::env::set_var("ROS_DOMAIN_ID", DOMAIN.to_string());
    let shutdown = Shutdown::new();
    let mut node = Node::new("batch_test", &RosArgs::default(), Some(DOMAIN)).expect("node");
    let me = node.fully_qualified_name();
    let reset = node.client::<ResetBatch_Request, ResetBatch_Response>(names::SIM_RESET_BATCH).expect("client");
    let engage = node.client::<Engage_Request, Engage_Response>(names::SIM_ENGAGE).expect("client");
    let act = node.publisher::<ActionBatch>(names::SIM_ACTION_BATCH, qos::control()).expect("pub");
    let obs = node.subscription::<ObservationBatch>(names::SIM_OBSERVATION_BATCH, qos::control()).expect("sub");
    let stats = std::thread::scope(|s| {
        // Stops the sim thread when an assertion fails (the scope would wait forever).
        let _stop = shutdown.trigger_on_drop();
        let sd = shutdown.clone();
        let args = RosArgs::parse(["--ros-args", "-p", "task:=reach"]).expect("args");
        let sim = s.spawn(move || sim_node::run(&args, &sd));
        reset.wait_ready(&node, Duration::from_secs(30)).expect("sim/reset_batch matched");
        let e = engage
            .call_idempotent(Engage_Request { driver: me.clone(), engage: true }, Duration::from_secs(5), 3)
            .expect("engage");
        assert!(e.ok, "{e:?}");
        let call = |num_envs: u32, slots: Vec<u32>| {
            let seeds = slots.iter().map(|&s| u64::from(s).wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ u64::MAX).collect();
            reset
                .call_idempotent(ResetBatch_Request { num_envs, slots, seeds }, Duration::from_secs(5), 3)
                .expect("reset_batch answers")
        };
        // Bad requests: a clear refusal, nothing made.
        for (k, slots, why) in [(0, vec![0], "num_envs"), (3, vec![1, 0], "increasing"), (3, vec![3], "outside")] {
            let r = call(k, slots);
            assert!(!r.ok && r.message.contains(why), "{r:?}");
        }
        let next = |want: u32| -> ObservationBatch {
            let t0 = Instant::now();
            loop {
                assert!(t0.elapsed() < Duration::from_secs(10), "no observation batch {want}");
                let got =
                    futures::executor::block_on(transport::node::with_timeout(Duration::from_secs(1), obs.recv()));
                if let Some(Ok((o, _))) = got {
                    if o.batch == want {
                        return o;
                    }
                }
            }
        };
        let r = call(5, vec![0, 1, 2, 3, 4]);
        assert!(r.ok, "{r:?}");
        let first = next(r.batch);
        assert_eq!((first.slots.clone(), first.obs_dim as usize), (vec![0, 1, 2, 3, 4], metaworld::OBS_DIM));
        assert_eq!(first.episode, vec![1; 5]);
        let d = metaworld::OBS_DIM;
        assert_eq!(first.observations[..d], first.observations[4 * d..], "copies of one task and goal");
        let send = |batch: u32, slots: Vec<u32>, actions: Vec<f64>, source: &str| {
            let header = Default::default();
            act.publish(ActionBatch { header, batch, slots, actions, source: source.into() }).expect("publish");
        };
        // The reference: a single env of the same task and goal stepped with the same actions.
        let mut reference = metaworld::make("reach").expect("env");
        metaworld::goals::set_mt50_goal(&mut reference, 0).expect("goal");
        let r0 = reference.reset().expect("reset");
        assert_eq!(first.observations[..d], r0[..], "slot 0 starts where the single env starts");
        let a = [0.5, -0.2, 0.1, 1.0];
        let b = [-1.0, 0.3, 0.0, -1.0];
        let mut actions = a.to_vec();
        actions.extend_from_slice(&b);
        // Slots 0 and 2 step; slot 1 waits.
        send(first.batch, vec![0, 2], actions.clone(), &me);
        let o1 = next(first.batch + 1);
        assert_eq!((o1.slots.clone(), o1.step.clone()), (vec![0, 2], vec![1, 1]));
        let s0 = reference.step(&a).expect("step");
        assert_eq!(o1.observations[..d], s0.obs[..], "slot 0 stepped as the single env");
        assert_eq!(o1.reward[0], s0.reward);
        assert_ne!(o1.observations[..d], o1.observations[d..], "each slot took its own action");
        // A repeat of the answered batch: the same answer again (a lost reply is recovered).
        send(first.batch, vec![0, 2], actions.clone(), &me);
        let again = next(first.batch + 1);
        assert_eq!(again.observations, o1.observations);
        // Dropped: a stale counter, another sender, a NaN, a slot outside, too few values.
        send(first.batch + 7, vec![0], a.to_vec(), &me);
        send(o1.batch, vec![1], a.to_vec(), "/someone/else");
        send(o1.batch, vec![1], vec![f64::NAN, 0.0, 0.0, 0.0], &me);
        send(o1.batch, vec![5], a.to_vec(), &me);
        send(o1.batch, vec![0, 1], a.to_vec(), &me);
        // Still answering the current batch.
        send(o1.batch, vec![0, 1, 2], [a, a, a].concat(), &me);
        let o2 = next(o1.batch + 1);
        assert_eq!(o2.step, vec![2, 1, 2]);
        // The answer before the last one is kept too (a learner keeps two steps out).
        send(first.batch, vec![0, 2], actions.clone(), &me);
        let older = next(first.batch + 1);
        assert_eq!(older.observations, o1.observations);
        shutdown.trigger();
        sim.join().expect("sim thread").expect("sim ran")
    });
    assert_eq!(stats.batch_resets, 5);
    assert_eq!(stats.batch_steps, 5);
    assert_eq!(stats.batch_repeats, 2);
    assert_eq!(stats.batch_dropped, 4, "{stats:?}");
    assert_eq!(stats.actions.not_engaged, 1, "{stats:?}");
}
