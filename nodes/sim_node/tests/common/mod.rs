//! Helpers shared by the sim node's tests that drive it over DDS (`mod common;` in each).
#![allow(dead_code)] // each test binary uses its own subset

use std::time::{Duration, Instant};

use crl_msgs::crl_msgs::msg::Observation;
use crl_msgs::crl_msgs::srv::{Engage_Request, Engage_Response, Reset_Request, Reset_Response};
use transport::Node;

/// The next sample of `sub` that `ok` accepts; fails the test after 20 s.
pub fn recv<T: crl_msgs::RosMessage + 'static>(
    sub: &transport::Subscription<T>,
    what: &str,
    ok: impl Fn(&T) -> bool,
) -> T {
    let t0 = Instant::now();
    loop {
        assert!(t0.elapsed() < Duration::from_secs(20), "no {what}");
        let got = futures::executor::block_on(transport::node::with_timeout(Duration::from_millis(500), sub.recv()));
        if let Some(Ok((m, _))) = got {
            if ok(&m) {
                return m;
            }
        }
    }
}

/// Waits until the sim answers `sim/reset` and `sub` (a topic it publishes)
/// has matched it, engages `node` as the driver and starts an episode; its
/// first observation.
pub fn engage_and_reset<T: crl_msgs::RosMessage + 'static>(
    node: &Node,
    engage: &transport::Client<Engage_Request, Engage_Response>,
    reset: &transport::Client<Reset_Request, Reset_Response>,
    sub: &transport::Subscription<T>,
) -> Observation {
    reset.wait_ready(node, Duration::from_secs(30)).expect("sim/reset matched");
    futures::executor::block_on(transport::node::with_timeout(Duration::from_secs(30), sub.wait_for_publisher(node)))
        .expect("publisher matched");
    let me = node.fully_qualified_name();
    let e =
        engage.call_idempotent(Engage_Request { driver: me, engage: true }, Duration::from_secs(5), 3).expect("engage");
    assert!(e.ok, "{e:?}");
    let r = reset.call_idempotent(Reset_Request { seed: 0 }, Duration::from_secs(5), 3).expect("reset");
    assert!(r.ok, "{r:?}");
    r.observation
}
