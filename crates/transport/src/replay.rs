//! Replay over DDS: a [`record::Sink`] that publishes every played message
//! on its topic with a typed publisher (created on first use, or up front
//! with [`DdsSink::prepare`]), so a recorded observation stream drives the
//! policy node again. `crl bag play` uses it; `record::play` does the timing
//! and the topic filters.
//!
//! Topic names are the recorded absolute names, resolved through the node
//! (so `--ros-args -r /crl/sim/observation:=/other` redirects a topic). QoS is
//! the graph's for the type ([`QosClass`]) with a deep history, so a fast
//! replay queues rather than evicts samples a reliable reader has not
//! acknowledged. Messages whose type is not a topic type (service or action
//! parts in a synthetic recording) are skipped and counted, not fatal.

use crate::erased::{self, CdrPublisher};
use crate::error::{Error, Result};
use crate::qos::QosClass;
use crate::Node;
use record::{Played, SinkError};
use serde::Serialize;
use std::collections::btree_map::Entry;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// History depth of the replay publishers.
pub const DEFAULT_DEPTH: usize = 1000;

/// Counters of a DDS replay.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct DdsPlayStats {
    /// Messages published, per topic.
    pub published: BTreeMap<String, u64>,
    /// Messages skipped because their type cannot be published, per topic.
    pub unsupported: BTreeMap<String, u64>,
}

struct Endpoint {
    type_name: String,
    publisher: Option<Box<dyn CdrPublisher>>,
}

/// Publishes played messages over DDS.
pub struct DdsSink<'n> {
    node: &'n mut Node,
    depth: usize,
    endpoints: BTreeMap<String, Endpoint>,
    stats: DdsPlayStats,
}

impl std::fmt::Debug for DdsSink<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DdsSink").field("node", &self.node).field("stats", &self.stats).finish_non_exhaustive()
    }
}

impl<'n> DdsSink<'n> {
    /// A sink publishing through `node`, with publisher history `depth`.
    pub fn new(node: &'n mut Node, depth: usize) -> Self {
        Self { node, depth, endpoints: BTreeMap::new(), stats: DdsPlayStats::default() }
    }

    /// Creates the publishers of `topics` (topic, type) now, so subscribers can
    /// match before the first message ([`Self::wait_for_subscribers`]).
    pub fn prepare<'a>(&mut self, topics: impl IntoIterator<Item = (&'a str, &'a str)>) -> Result<()> {
        for (topic, type_name) in topics {
            self.endpoint(topic, type_name)?;
        }
        Ok(())
    }

    /// Waits until every publisher has a matched subscription, or `timeout`;
    /// returns the topics still without one (sorted).
    pub fn wait_for_subscribers(&self, timeout: Duration) -> Vec<String> {
        let deadline = Instant::now() + timeout;
        loop {
            let missing: Vec<String> = self
                .endpoints
                .iter()
                .filter(|(_, e)| e.publisher.as_ref().is_some_and(|p| p.subscription_count(self.node) == 0))
                .map(|(t, _)| t.clone())
                .collect();
            if missing.is_empty() || Instant::now() >= deadline {
                return missing;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// What was published so far.
    pub fn stats(&self) -> &DdsPlayStats {
        &self.stats
    }

    fn endpoint(&mut self, topic: &str, type_name: &str) -> Result<&Endpoint> {
        let e = match self.endpoints.entry(topic.to_string()) {
            Entry::Occupied(o) => o.into_mut(),
            Entry::Vacant(v) => {
                let class = QosClass::for_type(type_name);
                let publisher = match erased::publisher(self.node, topic, type_name, class.deep(self.depth)) {
                    Ok(p) => Some(p),
                    Err(Error::UnsupportedType { .. }) => {
                        tracing::warn!(topic, type_name, "not a topic type; its messages are skipped");
                        None
                    }
                    Err(e) => return Err(e),
                };
                v.insert(Endpoint { type_name: type_name.to_string(), publisher })
            }
        };
        if e.type_name != type_name {
            return Err(Error::TypeMismatch {
                topic: topic.to_string(),
                existing: e.type_name.clone(),
                requested: type_name.to_string(),
            });
        }
        Ok(e)
    }

    /// Publishes one message (what [`record::Sink::send`] does, with this crate's error).
    pub fn publish(&mut self, topic: &str, type_name: &str, cdr: &[u8]) -> Result<()> {
        let published = match &self.endpoint(topic, type_name)?.publisher {
            Some(p) => {
                p.publish_cdr(cdr)?;
                true
            }
            None => false,
        };
        let counter = if published { &mut self.stats.published } else { &mut self.stats.unsupported };
        *counter.entry(topic.to_string()).or_default() += 1;
        Ok(())
    }
}

impl record::Sink for DdsSink<'_> {
    fn send(&mut self, m: &Played<'_>) -> std::result::Result<(), SinkError> {
        Ok(self.publish(m.topic, m.type_name, m.cdr)?)
    }
    /// `/clock` with the playback time (a rosgraph_msgs/Clock).
    fn clock(&mut self, log_time: u64) -> std::result::Result<(), SinkError> {
        use crl_msgs::rosgraph_msgs::msg::Clock;
        let cdr = crl_msgs::to_cdr(&Clock { clock: crate::clock::time_from_nanos(log_time) })
            .map_err(|e| format!("/clock: {e}"))?;
        Ok(self.publish(crate::names::CLOCK, <Clock as crl_msgs::RosMessage>::TYPE_NAME, &cdr)?)
    }
}
