//! DDS Security between nodes of this process (RustDDS's built-in plugins,
//! keystore and enclaves made by `transport::security` with openssl):
//! secured nodes with the right permissions talk; the samples of a
//! participant without certificates never arrive; a node with a valid
//! certificate but no permission to publish `sim/action` is refused; the
//! graph's bulk transfer works secured (and what it costs).
//! Builds with the `security` feature only (`scripts/test.sh` runs it).

#![cfg(feature = "security")] // cargo test -p transport --features security --test security
#![allow(clippy::unwrap_used)] // tests may unwrap

use crl_msgs::crl_msgs::msg::Action;
use futures::executor::block_on;
use std::time::{Duration, Instant};
use transport::node::with_timeout;
use transport::{
    names, qos, security, BulkEvent, BulkReceiver, BulkReceiverConfig, BulkSender, BulkSenderConfig, Node, RosArgs,
};

/// The tests of this file take turns: each starts secured participants
/// (handshakes signed and verified on 2 cores), and the bulk test's
/// secured / unsecured ratio would otherwise be measured against the other
/// test's traffic in one of its halves only.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn init_logs() {
    let _ = tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_test_writer()
        .try_init();
}

fn keystore(dir: &std::path::Path, enclaves: &[&str]) {
    security::create_keystore(dir).unwrap();
    for e in enclaves {
        security::create_enclave(dir, e, &security::denied_topics(e)).unwrap();
    }
}

fn secured(ks: &std::path::Path, name: &str, enclave: &str, domain: u16) -> Node {
    Node::new_secured(name, &RosArgs::default(), Some(domain), &security::enclave_dir(ks, enclave)).unwrap()
}

fn action(source: &str, step: u32) -> Action {
    Action { step, source: source.into(), action: vec![0.0; 4], ..Default::default() }
}

#[test]
fn secured_nodes_talk_outsiders_are_shut_out_and_permissions_hold() {
    let _turn = one_at_a_time();
    init_logs();
    assert!(std::env::var(security::ENABLE_ENV).is_err(), "the test process itself runs unsecured");
    let dir = tempfile::tempdir().unwrap();
    let ks = dir.path().join("keystore");
    keystore(&ks, &["/crl/learner", "/crl/sim", "/crl/recorder"]);
    let domain = 140;
    let mut learner = secured(&ks, "learner", "/crl/learner", domain);
    let mut sim = secured(&ks, "sim", "/crl/sim", domain);
    let mut outsider = Node::new("outsider", &RosArgs::default(), Some(domain)).unwrap();
    let to_sim = learner.publisher::<Action>(names::SIM_ACTION, qos::control()).unwrap();
    let at_sim = sim.subscription::<Action>(names::SIM_ACTION, qos::control()).unwrap();
    let intruder = outsider.publisher::<Action>(names::SIM_ACTION, qos::control()).unwrap();
    let eavesdropper = outsider.subscription::<Action>(names::SIM_ACTION, qos::control()).unwrap();

    // A certificate of this keystore, but permissions that deny sim/action.
    let mut recorder = secured(&ks, "recorder", "/crl/recorder", domain);
    let refused = recorder.publisher::<Action>(names::SIM_ACTION, qos::control());
    assert!(refused.is_err(), "a node without permission to publish sim/action got a writer");

    let (mut from_learner, mut from_outsider, mut overheard) = (0, 0, 0);
    let t0 = Instant::now();
    let mut step = 0;
    while t0.elapsed() < Duration::from_secs(20) && (from_learner < 20 || t0.elapsed() < Duration::from_secs(6)) {
        step += 1;
        let _ = to_sim.publish(action("/crl/learner", step));
        let _ = intruder.publish(action("/crl/learner", 1_000_000 + step));
        std::thread::sleep(Duration::from_millis(50));
        while let Some((a, _)) = at_sim.try_recv().unwrap() {
            if a.step >= 1_000_000 {
                from_outsider += 1;
            } else {
                from_learner += 1;
            }
        }
        while eavesdropper.try_recv().unwrap().is_some() {
            overheard += 1;
        }
    }
    assert!(from_learner >= 20, "secured learner -> secured sim: {from_learner} actions in {:?}", t0.elapsed());
    assert_eq!(from_outsider, 0, "an unauthenticated participant's actions reached the secured sim");
    // Not encrypted (transport::security::governance_xml says why): an
    // outsider may still read what the secured nodes publish. Printed, so a
    // RustDDS that encrypts shows up here.
    println!(
        "outsider: {from_outsider} of {step} injected actions accepted; read {overheard} secured actions (no encryption); sees {} secured writers",
        eavesdropper.publisher_count(&outsider)
    );
}

/// A bulk transfer between secured nodes arrives intact; its speed beside
/// the same transfer unsecured, in the same run (printed; not asserted:
/// timings on a shared CI machine).
#[test]
fn secured_bulk_transfer_and_its_cost() {
    let _turn = one_at_a_time();
    init_logs();
    let dir = tempfile::tempdir().unwrap();
    let ks = dir.path().join("keystore");
    keystore(&ks, &["/crl/learner", "/crl/distiller"]);
    let data: Vec<u8> = (0..20_000_000u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8).collect();
    let mut rates = Vec::new();
    for (k, secure) in [false, true].into_iter().enumerate() {
        let domain = 141 + k as u16;
        let (mut tx_node, mut rx_node) = if secure {
            (secured(&ks, "learner", "/crl/learner", domain), secured(&ks, "distiller", "/crl/distiller", domain))
        } else {
            (
                Node::new("learner", &RosArgs::default(), Some(domain)).unwrap(),
                Node::new("distiller", &RosArgs::default(), Some(domain)).unwrap(),
            )
        };
        let tx = BulkSender::new(&mut tx_node, names::LEARNER_DISTILL_DATA, BulkSenderConfig::default()).unwrap();
        let rx = BulkReceiver::new(&mut rx_node, names::LEARNER_DISTILL_DATA, BulkReceiverConfig::default()).unwrap();
        let wait = Duration::from_secs(30);
        block_on(async {
            with_timeout(wait, tx.chunk_publisher().wait_for_subscription(&tx_node)).await.expect("chunks matched");
            with_timeout(wait, rx.request_publisher().wait_for_subscription(&rx_node)).await.expect("requests matched");
        });
        let t0 = Instant::now();
        let (sent, event) = block_on(async {
            let both = std::pin::pin!(futures::future::join(
                tx.send("test/bytes", "{}", data.clone()),
                with_timeout(Duration::from_secs(120), rx.next_event())
            ));
            let serve = std::pin::pin!(tx.serve_requests());
            match futures::future::select(both, serve).await {
                futures::future::Either::Left((v, _)) => v,
                futures::future::Either::Right((r, _)) => panic!("serving requests stopped: {r:?}"),
            }
        });
        sent.unwrap();
        let Some(Ok(BulkEvent::Complete(p))) = event else { panic!("secure: {secure}: {event:?}") };
        let secs = t0.elapsed().as_secs_f64();
        assert_eq!(p.data, data, "secure: {secure}: intact");
        rates.push(data.len() as f64 / 1e6 / secs);
    }
    println!(
        "bulk 20 MB: unsecured {:.1} MB/s, secured {:.1} MB/s, ratio secured / unsecured {:.3}",
        rates[0],
        rates[1],
        rates[1] / rates[0]
    );
}
