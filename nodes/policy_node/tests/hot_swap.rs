//! The running policy node (DDS domain 98) refuses every bad weight set that
//! arrives on its bulk topic and keeps serving the old policy meanwhile:
//! wrong observation width, tensors whose shapes contradict the declared
//! architecture, a head count that does not match the task list, metadata
//! that is not JSON, metadata of an unknown schema and of no schema (what
//! senders wrote before the schema existed), and a corrupted transfer
//! (SHA-256 mismatch). A good set sent after them is installed, so the bad
//! ones were all processed; then a PPO policy (the other weights format)
//! replaces it. Every answer says which version computed it
//! (`policy_version`), and the test checks it for each action. Bad
//! `policy/act` requests (wrong length, empty, NaN, infinite, unknown task)
//! get a clear refusal and change nothing.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use crl_msgs::crl_msgs::msg::BulkChunk;
use crl_msgs::crl_msgs::srv::{Act_Request, Act_Response};
use rand::SeedableRng;
use rl::{Actor, ActorSpec, MlpConfig};
use transport::contract::{WeightsMeta, KIND_WEIGHTS};
use transport::runtime::Shutdown;
use transport::{names, qos, BulkSender, BulkSenderConfig, Node, RosArgs};

const DOMAIN: u16 = 98;

fn actor(obs_dim: usize, hidden: &[usize], heads: usize, seed: u64) -> Actor {
    let spec = ActorSpec {
        obs_dim,
        act_dim: metaworld::ACT_DIM,
        n_heads: heads,
        mlp: MlpConfig::relu(hidden),
        log_std_min: -5.0,
        log_std_max: 2.0,
    };
    Actor::new(spec, &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed)).expect("actor")
}

fn meta(tasks: &[&str], version: u32) -> String {
    WeightsMeta { tasks: tasks.iter().map(|t| t.to_string()).collect(), version, trained: None }.to_metadata()
}

/// Safetensors bytes whose declared `actor_spec` says `hidden` while the
/// tensors keep their real shapes: a file that parses but is not that network.
fn with_declared_hidden(bytes: &[u8], hidden: &[usize]) -> Vec<u8> {
    let n = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes")) as usize;
    let mut header: BTreeMap<String, serde_json::Value> =
        serde_json::from_slice(&bytes[8..8 + n]).expect("safetensors header");
    let md = header.get_mut("__metadata__").expect("metadata");
    let mut spec: serde_json::Value = serde_json::from_str(md["actor_spec"].as_str().expect("spec")).expect("json");
    spec["mlp"]["hidden"] = serde_json::json!(hidden);
    md["actor_spec"] = serde_json::Value::String(spec.to_string());
    let mut h = serde_json::to_vec(&header).expect("header");
    while h.len() % 8 != 0 {
        h.push(b' ');
    }
    let mut out = (h.len() as u64).to_le_bytes().to_vec();
    out.extend_from_slice(&h);
    out.extend_from_slice(&bytes[8 + n..]);
    out
}

#[test]
fn bad_weights_are_refused_while_the_old_policy_keeps_serving() {
    std::env::set_var("ROS_DOMAIN_ID", DOMAIN.to_string());
    let shutdown = Shutdown::new();
    let obs: Vec<f64> = (0..metaworld::OBS_DIM).map(|k| (k as f64 * 0.37).sin() * 0.3).collect();
    let good1 = actor(metaworld::OBS_DIM, &[32, 32], 1, 1);
    let good2 = actor(metaworld::OBS_DIM, &[32, 32], 1, 2);
    let mut node = Node::new("hot_swap_test", &RosArgs::default(), Some(DOMAIN)).expect("node");
    let sender =
        BulkSender::new(&mut node, names::DISTILLER_OFFLINE_ACTOR, BulkSenderConfig::default()).expect("sender");
    let raw = node.publisher::<BulkChunk>(names::DISTILLER_OFFLINE_ACTOR, qos::bulk_chunks()).expect("raw");
    let act = node.client::<Act_Request, Act_Response>(names::POLICY_ACT).expect("client");
    let stop_serving = Shutdown::new();
    std::thread::scope(|s| {
        let sd = shutdown.clone();
        let policy = s.spawn(move || policy_node::run(&RosArgs::default(), &sd));
        act.wait_ready(&node, Duration::from_secs(30)).expect("policy/act matched");
        let (sender, stop) = (&sender, stop_serving.clone());
        s.spawn(move || {
            while !stop.is_set() {
                let _ = futures::executor::block_on(transport::node::with_timeout(
                    Duration::from_millis(200),
                    sender.serve_requests(),
                ));
            }
        });
        let call = || {
            act.call_idempotent(
                Act_Request { task: "reach".into(), observation: obs.clone() },
                Duration::from_secs(5),
                3,
            )
            .expect("policy/act answers")
        };
        let send = |bytes: Vec<u8>, metadata: &str| {
            futures::executor::block_on(sender.send(KIND_WEIGHTS, metadata, bytes)).expect("sent");
        };
        let wait_version = |v: u32| -> Act_Response {
            let t0 = Instant::now();
            loop {
                let r = call();
                if r.ok && r.policy_version == v {
                    return r;
                }
                assert!(t0.elapsed() < Duration::from_secs(30), "never served version {v}: {r:?}");
                std::thread::sleep(Duration::from_millis(20));
            }
        };

        let first = call();
        assert!(!first.ok && first.message.contains("no policy"), "{first:?}");
        send(good1.to_safetensors().expect("bytes"), &meta(&["reach"], 1));
        let v1 = wait_version(1);
        assert_eq!(v1.action.len(), metaworld::ACT_DIM);

        // The bad sets, then a good one: transfers are handled in order.
        send(actor(20, &[32, 32], 1, 3).to_safetensors().expect("bytes"), &meta(&["reach"], 7));
        send(with_declared_hidden(&good2.to_safetensors().expect("bytes"), &[16, 16]), &meta(&["reach"], 8));
        send(good2.to_safetensors().expect("bytes"), &meta(&["reach", "push"], 9));
        send(good2.to_safetensors().expect("bytes"), "{not json");
        let unknown_schema = meta(&["reach"], 11).replace(r#""schema":1"#, r#""schema":99"#);
        assert!(unknown_schema.contains(r#""schema":99"#), "{unknown_schema}");
        send(good2.to_safetensors().expect("bytes"), &unknown_schema);
        send(good2.to_safetensors().expect("bytes"), r#"{"tasks":["reach"],"version":12}"#);
        let payload = good2.to_safetensors().expect("bytes");
        raw.publish(BulkChunk {
            transfer_id: "corrupted-1".into(),
            kind: KIND_WEIGHTS.into(),
            metadata: meta(&["reach"], 10),
            index: 0,
            count: 1,
            total_bytes: payload.len() as u64,
            sha256: [0u8; 32],
            data: payload,
        })
        .expect("raw chunk");
        // Meanwhile every answer is still version 1's, action unchanged.
        for _ in 0..20 {
            let r = call();
            assert_eq!((r.ok, r.policy_version, &r.action), (true, 1, &v1.action), "{r:?}");
        }
        send(good2.to_safetensors().expect("bytes"), &meta(&["reach"], 2));
        let v2 = wait_version(2);
        assert_ne!(v2.action, v1.action, "the new weights serve");
        // PPO's policy (state-independent std, clipped actions) is served too.
        let ppo = rl::IndepGaussian::init(
            metaworld::OBS_DIM,
            metaworld::ACT_DIM,
            1,
            &MlpConfig::relu(&[32, 32]),
            -0.5,
            &mut rand_chacha::ChaCha8Rng::seed_from_u64(4),
        )
        .expect("ppo policy");
        send(rl::GaussianPolicy::to_safetensors(&ppo).expect("bytes"), &meta(&["reach"], 3));
        let v3 = wait_version(3);
        assert!(v3.action.iter().all(|a| (-1.0..=1.0).contains(a)) && v3.action != v2.action, "{v3:?}");

        // Bad requests: a clear refusal each, the node alive, the policy unchanged.
        let mut nan = obs.clone();
        nan[5] = f64::NAN;
        let bad: [(&str, Vec<f64>, &str); 5] = [
            ("reach", obs[..10].to_vec(), "10 values, expected 39"),
            ("reach", Vec::new(), "0 values, expected 39"),
            ("reach", nan, "NaN or infinite"),
            ("reach", vec![f64::INFINITY; metaworld::OBS_DIM], "NaN or infinite"),
            ("no-such-task", obs.clone(), "has no head; the policy knows reach"),
        ];
        for (task, observation, why) in bad {
            let r = act
                .call_idempotent(Act_Request { task: task.into(), observation }, Duration::from_secs(5), 3)
                .expect("policy/act answers a bad request");
            assert!(!r.ok && r.message.contains(why) && r.action.is_empty(), "{why}: {r:?}");
            assert_eq!(r.policy_version, 3, "the refusal names the served version");
        }
        assert_eq!(call().action, v3.action, "still version 3, unchanged");

        stop_serving.trigger();
        shutdown.trigger();
        let stats = policy.join().expect("no panic").expect("policy node ran");
        assert_eq!(stats.swaps, 3, "{stats:?}");
        assert_eq!(stats.rejected_weights, 7, "{stats:?}");
        assert!(stats.act_refused >= 6 && stats.act_ok >= 23, "{stats:?}");
    });
}
