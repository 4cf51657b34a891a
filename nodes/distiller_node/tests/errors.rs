//! Every error path of `distiller/distill` on the running distiller node
//! (DDS domain 73): a task outside the sequence, distillation data that never
//! arrives, data with unreadable metadata, data of the wrong width, an online
//! actor that never comes for the data's task and version, online-actor bytes that are not
//! weights, an online actor of another architecture. Each is refused with a clear message, the node stays up and
//! nothing changes (no offline actor is published); a good request after
//! them distils and publishes version 1.

use std::time::{Duration, Instant};

use continual::distill::DistillSet;
use continual::learner::States;
use crl_msgs::crl_msgs::msg::PolicyInfo;
use crl_msgs::crl_msgs::srv::{Distill_Request, Distill_Response};
use rand::SeedableRng;
use rl::{Actor, ActorSpec, MlpConfig};
use transport::contract::{DistillDataMeta, TaskRef, WeightsMeta, KIND_DISTILL_BUFFER, KIND_WEIGHTS};
use transport::runtime::Shutdown;
use transport::{names, qos, BulkReceiver, BulkReceiverConfig, BulkSender, BulkSenderConfig, Node, RosArgs};

const DOMAIN: u16 = 73;

fn actor(obs_dim: usize, hidden: &[usize], seed: u64) -> Actor {
    let spec = ActorSpec {
        obs_dim,
        act_dim: metaworld::ACT_DIM,
        n_heads: 1,
        mlp: MlpConfig::relu(hidden),
        log_std_min: -5.0,
        log_std_max: 2.0,
    };
    Actor::new(spec, &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed)).expect("actor")
}

/// Distillation data of `rows` states of width `obs_dim`, labelled by `a`.
fn data(a: &Actor, obs_dim: usize, rows: usize) -> Vec<u8> {
    let mut p = rl::policy_from_safetensors(&a.to_safetensors().expect("bytes")).expect("policy");
    let obs: Vec<f32> = (0..rows * obs_dim).map(|k| ((k as f32) * 0.013).sin() * 0.3).collect();
    let set = DistillSet::label_states(p.as_mut(), 0, States { obs, rows });
    set.to_tensor_file(obs_dim, metaworld::ACT_DIM).to_bytes().expect("tensor file")
}

#[test]
fn every_distill_error_is_refused_and_changes_nothing() {
    std::env::set_var("ROS_DOMAIN_ID", DOMAIN.to_string());
    let cfg_path = std::env::temp_dir().join(format!("crl-distiller-errors-{}.json", std::process::id()));
    let cfg = serde_json::json!({
        "name": "distiller-errors", "tasks": ["reach", "push"], "method": "rnd", "algo": "sac",
        "steps_per_task": 1000, "seed": 3, "distill": {"epochs": 1}
    });
    std::fs::write(&cfg_path, cfg.to_string()).expect("config");
    let shutdown = Shutdown::new();
    let mut node = Node::new("distill_test", &RosArgs::default(), Some(DOMAIN)).expect("node");
    let online = BulkSender::new(&mut node, names::LEARNER_ONLINE_ACTOR, BulkSenderConfig::default()).expect("tx");
    let dataset = BulkSender::new(&mut node, names::LEARNER_DISTILL_DATA, BulkSenderConfig::default()).expect("tx");
    let distill = node.client::<Distill_Request, Distill_Response>(names::DISTILLER_DISTILL).expect("client");
    let info = node.subscription::<PolicyInfo>(names::DISTILLER_POLICY_INFO, qos::latched()).expect("sub");
    // A second reader of the online actors: when it has a transfer, the
    // distiller (matched to the same writer, on the same host) has it too.
    let online_seen =
        BulkReceiver::new(&mut node, names::LEARNER_ONLINE_ACTOR, BulkReceiverConfig::default()).expect("rx");
    let stop_serving = Shutdown::new();
    let stats = std::thread::scope(|s| {
        let _stop = (shutdown.trigger_on_drop(), stop_serving.trigger_on_drop());
        let sd = shutdown.clone();
        let args = RosArgs::parse([
            "--ros-args".to_string(),
            "-p".into(),
            format!("config:={}", cfg_path.display()),
            "-p".into(),
            "wait_secs:=1".into(),
        ])
        .expect("args");
        let distiller = s.spawn(move || distiller_node::run(&args, &sd));
        for tx in [&online, &dataset] {
            let stop = stop_serving.clone();
            s.spawn(move || {
                while !stop.is_set() {
                    let _ = futures::executor::block_on(transport::node::with_timeout(
                        Duration::from_millis(200),
                        tx.serve_requests(),
                    ));
                }
            });
        }
        distill.wait_ready(&node, Duration::from_secs(30)).expect("distiller/distill matched");
        for tx in [&online, &dataset] {
            futures::executor::block_on(transport::node::with_timeout(
                Duration::from_secs(30),
                tx.chunk_publisher().wait_for_subscription(&node),
            ))
            .expect("the distiller subscribes to the bulk topics");
        }
        let call = |task: &str, data_transfer_id: &str| {
            distill
                .call_idempotent(
                    Distill_Request { task: task.into(), data_transfer_id: data_transfer_id.into() },
                    Duration::from_secs(20),
                    2,
                )
                .expect("distiller/distill answers")
        };
        let reach = TaskRef { task: "reach".into(), index: 0 };
        // Every case has its own learner version: the distiller takes only the
        // online actor of the data's task and version, so no case can be
        // answered with the actor of the case before it.
        let weights_meta = |index: u32, version: u32| {
            WeightsMeta { tasks: vec!["reach".into()], version, trained: Some(TaskRef { task: "reach".into(), index }) }
                .to_metadata()
        };
        let data_meta = |version: u32| DistillDataMeta { task: reach.clone(), version }.to_metadata();
        let send = |tx: &BulkSender, kind: &str, meta: &str, bytes: Vec<u8>| {
            futures::executor::block_on(tx.send(kind, meta, bytes)).expect("sent").transfer_id
        };
        let send_online = |meta: &str, bytes: Vec<u8>| {
            let id = send(&online, KIND_WEIGHTS, meta, bytes);
            let t0 = Instant::now();
            while online_seen.latest().is_none_or(|p| p.transfer_id != id) {
                let _ = futures::executor::block_on(transport::node::with_timeout(
                    Duration::from_millis(100),
                    online_seen.next_event(),
                ));
                assert!(t0.elapsed() < Duration::from_secs(20), "online actor {id} not received");
            }
        };
        // The config's SAC actor (256 x 256): what the offline actor's trunk copies.
        let a = actor(metaworld::OBS_DIM, &[256, 256], 1);
        let refused = |r: Distill_Response, why: &str| {
            assert!(!r.ok && r.message.contains(why) && r.policy_version == 0, "{why}: {r:?}");
        };

        refused(call("no-such-task", "x"), "is not in the sequence");
        refused(call("reach", "never-sent"), "did not arrive");
        let id = send(&dataset, KIND_DISTILL_BUFFER, "{not json", data(&a, metaworld::OBS_DIM, 50));
        refused(call("reach", &id), "metadata");
        let id = send(&dataset, KIND_DISTILL_BUFFER, &data_meta(1), data(&actor(20, &[32, 32], 2), 20, 50));
        send_online(&weights_meta(0, 1), a.to_safetensors().expect("bytes"));
        refused(call("reach", &id), "distill data");
        let good_data = data(&a, metaworld::OBS_DIM, 50);
        // The only online actor of this version is for another task of the sequence.
        send_online(&weights_meta(1, 2), a.to_safetensors().expect("bytes"));
        let id = send(&dataset, KIND_DISTILL_BUFFER, &data_meta(2), good_data.clone());
        refused(call("reach", &id), "online actor for task 0 (version 2) did not arrive");
        send_online(&weights_meta(0, 3), b"\x07not weights".to_vec());
        let id = send(&dataset, KIND_DISTILL_BUFFER, &data_meta(3), good_data.clone());
        refused(call("reach", &id), "online actor: weights");
        // An online actor of another architecture than the sequence's.
        send_online(&weights_meta(0, 4), actor(metaworld::OBS_DIM, &[32, 32], 3).to_safetensors().expect("bytes"));
        let id = send(&dataset, KIND_DISTILL_BUFFER, &data_meta(4), good_data.clone());
        refused(call("reach", &id), "trunks differ");

        // Nothing was distilled or published meanwhile.
        let none = futures::executor::block_on(transport::node::with_timeout(Duration::from_millis(300), info.recv()));
        assert!(none.is_none(), "no policy_info before a good distillation: {none:?}");

        send_online(&weights_meta(0, 5), a.to_safetensors().expect("bytes"));
        let id = send(&dataset, KIND_DISTILL_BUFFER, &data_meta(5), good_data);
        let r = call("reach", &id);
        assert!(r.ok && r.policy_version == 1, "{r:?}");
        let t0 = Instant::now();
        let got = loop {
            assert!(t0.elapsed() < Duration::from_secs(10), "no policy_info");
            if let Some(Ok((p, _))) =
                futures::executor::block_on(transport::node::with_timeout(Duration::from_millis(500), info.recv()))
            {
                break p;
            }
        };
        assert_eq!((got.version, got.tasks.clone()), (1, vec!["reach".to_string(), "push".to_string()]));
        shutdown.trigger();
        stop_serving.trigger();
        distiller.join().expect("distiller thread").expect("distiller ran")
    });
    let _ = std::fs::remove_file(&cfg_path);
    assert_eq!(stats.distilled, 1, "{stats:?}");
}
