//! From ROS 2 type names to typed DDS endpoints and back to CDR bytes.
//!
//! This crate's subscriptions and publishers are typed (`Subscription<T>`), a
//! recording is not (topic, type name, CDR). This module bridges the two with
//! one `match` over the `crl_msgs` message types ([`dispatch!`]), a type-erased
//! subscription that yields CDR ([`subscribe`]) and a type-erased publisher
//! that takes CDR ([`CdrPublisher`]). CDR of the generated types is
//! deterministic, so re-encoding a received value gives the bytes a
//! little-endian ROS 2 peer put on the wire (a big-endian peer's samples are
//! stored in little-endian CDR: same values, other byte order).
//!
//! The recorder node subscribes through it, [`crate::replay`] publishes
//! through it. Which profile a topic gets is [`crate::qos::QosClass`]'s choice
//! (from the type alone), so the recorder matches every publisher of the graph
//! and the player offers what the original publishers offered.

use crate::error::{Error, Result};
use crate::{names, Node, QosProfile};
use crl_msgs::RosMessage;
use futures::stream::{LocalBoxStream, StreamExt};
use std::rc::Rc;

/// Calls `$f::<T>($args...)` for the message type `T` named `$type_name`
/// (`pkg/msg/Type`); evaluates to `None` for any other name (services,
/// actions, unknown types).
macro_rules! dispatch {
    ($type_name:expr, $f:ident ( $($arg:expr),* $(,)? )) => {{
        use crl_msgs::builtin_interfaces::msg as bi;
        use crl_msgs::crl_msgs::msg as crl;
        use crl_msgs::control_msgs::msg as control;
        use crl_msgs::geometry_msgs::msg as geo;
        use crl_msgs::lifecycle_msgs::msg as lc;
        use crl_msgs::rcl_interfaces::msg as rcl;
        use crl_msgs::rosgraph_msgs::msg as rosgraph;
        use crl_msgs::sensor_msgs::msg as sensor;
        use crl_msgs::std_msgs::msg as std_msgs;
        use crl_msgs::tf2_msgs::msg as tf2;
        use crl_msgs::RosMessage as _;
        let t: &str = $type_name;
        if t == crl::Observation::TYPE_NAME { Some($f::<crl::Observation>($($arg),*)) }
        else if t == crl::Action::TYPE_NAME { Some($f::<crl::Action>($($arg),*)) }
        else if t == crl::ObservationBatch::TYPE_NAME { Some($f::<crl::ObservationBatch>($($arg),*)) }
        else if t == crl::ActionBatch::TYPE_NAME { Some($f::<crl::ActionBatch>($($arg),*)) }
        else if t == crl::BulkChunk::TYPE_NAME { Some($f::<crl::BulkChunk>($($arg),*)) }
        else if t == crl::BulkRequest::TYPE_NAME { Some($f::<crl::BulkRequest>($($arg),*)) }
        else if t == crl::PolicyInfo::TYPE_NAME { Some($f::<crl::PolicyInfo>($($arg),*)) }
        else if t == crl::Progress::TYPE_NAME { Some($f::<crl::Progress>($($arg),*)) }
        else if t == crl::Results::TYPE_NAME { Some($f::<crl::Results>($($arg),*)) }
        else if t == crl::NodeEvent::TYPE_NAME { Some($f::<crl::NodeEvent>($($arg),*)) }
        else if t == sensor::JointState::TYPE_NAME { Some($f::<sensor::JointState>($($arg),*)) }
        else if t == sensor::CompressedImage::TYPE_NAME { Some($f::<sensor::CompressedImage>($($arg),*)) }
        else if t == rosgraph::Clock::TYPE_NAME { Some($f::<rosgraph::Clock>($($arg),*)) }
        else if t == geo::PoseStamped::TYPE_NAME { Some($f::<geo::PoseStamped>($($arg),*)) }
        else if t == geo::Pose::TYPE_NAME { Some($f::<geo::Pose>($($arg),*)) }
        else if t == geo::Point::TYPE_NAME { Some($f::<geo::Point>($($arg),*)) }
        else if t == geo::Quaternion::TYPE_NAME { Some($f::<geo::Quaternion>($($arg),*)) }
        else if t == geo::Vector3::TYPE_NAME { Some($f::<geo::Vector3>($($arg),*)) }
        else if t == geo::Twist::TYPE_NAME { Some($f::<geo::Twist>($($arg),*)) }
        else if t == geo::TwistStamped::TYPE_NAME { Some($f::<geo::TwistStamped>($($arg),*)) }
        else if t == geo::Transform::TYPE_NAME { Some($f::<geo::Transform>($($arg),*)) }
        else if t == geo::TransformStamped::TYPE_NAME { Some($f::<geo::TransformStamped>($($arg),*)) }
        else if t == tf2::TFMessage::TYPE_NAME { Some($f::<tf2::TFMessage>($($arg),*)) }
        else if t == control::GripperCommand::TYPE_NAME { Some($f::<control::GripperCommand>($($arg),*)) }
        else if t == std_msgs::Header::TYPE_NAME { Some($f::<std_msgs::Header>($($arg),*)) }
        else if t == bi::Time::TYPE_NAME { Some($f::<bi::Time>($($arg),*)) }
        else if t == bi::Duration::TYPE_NAME { Some($f::<bi::Duration>($($arg),*)) }
        else if t == lc::TransitionEvent::TYPE_NAME { Some($f::<lc::TransitionEvent>($($arg),*)) }
        else if t == lc::TransitionDescription::TYPE_NAME { Some($f::<lc::TransitionDescription>($($arg),*)) }
        else if t == lc::Transition::TYPE_NAME { Some($f::<lc::Transition>($($arg),*)) }
        else if t == lc::State::TYPE_NAME { Some($f::<lc::State>($($arg),*)) }
        else if t == rcl::FloatingPointRange::TYPE_NAME { Some($f::<rcl::FloatingPointRange>($($arg),*)) }
        else if t == rcl::IntegerRange::TYPE_NAME { Some($f::<rcl::IntegerRange>($($arg),*)) }
        else if t == rcl::ListParametersResult::TYPE_NAME { Some($f::<rcl::ListParametersResult>($($arg),*)) }
        else if t == rcl::Parameter::TYPE_NAME { Some($f::<rcl::Parameter>($($arg),*)) }
        else if t == rcl::ParameterDescriptor::TYPE_NAME { Some($f::<rcl::ParameterDescriptor>($($arg),*)) }
        else if t == rcl::ParameterEvent::TYPE_NAME { Some($f::<rcl::ParameterEvent>($($arg),*)) }
        else if t == rcl::ParameterType::TYPE_NAME { Some($f::<rcl::ParameterType>($($arg),*)) }
        else if t == rcl::ParameterValue::TYPE_NAME { Some($f::<rcl::ParameterValue>($($arg),*)) }
        else if t == rcl::SetParametersResult::TYPE_NAME { Some($f::<rcl::SetParametersResult>($($arg),*)) }
        else { None }
    }};
}

/// Every topic of the graph (`names::ALL` topics and bulk topics, plus each
/// bulk topic's `<name>/request`, and with `drivers` > 1 the topics of drivers
/// 1.. ([`names::driver_topics`])), resolved for `node` (namespace, remaps),
/// with its type, sorted by resolved name.
pub fn graph_topics(node: &Node, drivers: usize) -> Result<Vec<(String, String)>> {
    use crl_msgs::crl_msgs::msg::BulkRequest;
    let mut out = Vec::new();
    for j in 1..drivers {
        for (name, type_name) in names::driver_topics(j) {
            out.push((node.resolver().resolve(&name)?, type_name.to_string()));
        }
    }
    for (name, kind, type_name) in names::ALL {
        match kind {
            names::Kind::Topic => out.push((node.resolver().resolve(name)?, type_name.to_string())),
            names::Kind::Bulk => {
                out.push((node.resolver().resolve(name)?, type_name.to_string()));
                let request = names::bulk_request_topic(name);
                out.push((node.resolver().resolve(&request)?, BulkRequest::TYPE_NAME.to_string()));
            }
            names::Kind::Service | names::Kind::Action => {}
        }
    }
    out.sort();
    out.dedup();
    Ok(out)
}

/// One received sample, as CDR.
#[derive(Debug)]
pub struct Sample {
    /// Index of the subscription (the order of [`subscribe`] calls).
    pub index: usize,
    /// Encapsulation header + little-endian CDR.
    pub cdr: Vec<u8>,
    /// The publisher's source timestamp, if the sample carried one.
    pub source_nanos: Option<u64>,
    /// The writer that published it, and its sequence number there (one more
    /// per sample it wrote): a gap is samples this reader never got.
    pub publisher: ros2_client::Gid,
    pub sequence_number: i64,
}

/// A subscription whose samples come out as CDR.
pub struct ErasedSubscription {
    /// Samples in arrival order; never ends while the node lives.
    pub stream: LocalBoxStream<'static, Result<Sample>>,
    /// Malformed samples dropped so far (transport counts them).
    pub malformed: Box<dyn Fn() -> u64>,
}

impl std::fmt::Debug for ErasedSubscription {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ErasedSubscription").field("malformed", &(self.malformed)()).finish_non_exhaustive()
    }
}

fn subscribe_typed<T: RosMessage + 'static>(
    node: &mut Node,
    topic: &str,
    qos: QosProfile,
    index: usize,
) -> Result<ErasedSubscription> {
    let sub = Rc::new(node.subscription::<T>(topic, qos)?);
    let counter = sub.clone();
    let topic = topic.to_string();
    let stream = futures::stream::unfold(sub, move |sub| {
        let topic = topic.clone();
        async move {
            let item = match sub.recv().await {
                Ok((value, info)) => match crl_msgs::to_cdr(&value) {
                    Ok(cdr) => {
                        let source_nanos = info.source_timestamp().and_then(|t| u64::try_from(t.to_nanos()).ok());
                        Ok(Sample {
                            index,
                            cdr,
                            source_nanos,
                            publisher: info.publisher_gid(),
                            sequence_number: info.sequence_number(),
                        })
                    }
                    Err(source) => Err(Error::Cdr { topic, type_name: T::TYPE_NAME.to_string(), source }),
                },
                Err(e) => Err(e),
            };
            Some((item, sub))
        }
    })
    .boxed_local();
    Ok(ErasedSubscription { stream, malformed: Box::new(move || counter.malformed()) })
}

/// Subscribes to `topic` as `type_name`; the `index` tags its samples.
pub fn subscribe(
    node: &mut Node,
    topic: &str,
    type_name: &str,
    qos: QosProfile,
    index: usize,
) -> Result<ErasedSubscription> {
    dispatch!(type_name, subscribe_typed(node, topic, qos, index))
        .unwrap_or_else(|| Err(Error::UnsupportedType { topic: topic.to_string(), type_name: type_name.to_string() }))
}

/// A publisher that takes CDR: decodes it as its type and publishes the value.
pub trait CdrPublisher {
    /// Decodes `cdr` and publishes it.
    fn publish_cdr(&self, cdr: &[u8]) -> Result<()>;
    /// Subscriptions matched so far.
    fn subscription_count(&self, node: &Node) -> usize;
}

struct Typed<T: RosMessage> {
    publisher: crate::Publisher<T>,
    topic: String,
}

impl<T: RosMessage> CdrPublisher for Typed<T> {
    fn publish_cdr(&self, cdr: &[u8]) -> Result<()> {
        let value: T = crl_msgs::from_cdr(cdr).map_err(|source| Error::Cdr {
            topic: self.topic.clone(),
            type_name: T::TYPE_NAME.to_string(),
            source,
        })?;
        self.publisher.publish(value)
    }

    fn subscription_count(&self, node: &Node) -> usize {
        self.publisher.subscription_count(node)
    }
}

fn publisher_typed<T: RosMessage + 'static>(
    node: &mut Node,
    topic: &str,
    qos: QosProfile,
) -> Result<Box<dyn CdrPublisher>> {
    let publisher = node.publisher::<T>(topic, qos)?;
    Ok(Box::new(Typed { publisher, topic: topic.to_string() }))
}

/// A publisher of `type_name` on `topic`.
pub fn publisher(node: &mut Node, topic: &str, type_name: &str, qos: QosProfile) -> Result<Box<dyn CdrPublisher>> {
    dispatch!(type_name, publisher_typed(node, topic, qos))
        .unwrap_or_else(|| Err(Error::UnsupportedType { topic: topic.to_string(), type_name: type_name.to_string() }))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap
mod tests {
    use super::*;

    fn names_of_dispatch<T: RosMessage>() -> &'static str {
        T::TYPE_NAME
    }

    #[test]
    fn dispatch_covers_every_generated_message_type_and_nothing_else() {
        for (type_name, _, _) in crl_msgs::ALL_TYPES {
            let got = dispatch!(type_name, names_of_dispatch());
            if type_name.contains("/msg/") {
                assert_eq!(got, Some(*type_name), "{type_name}");
            } else {
                assert_eq!(got, None, "{type_name} is not a topic type");
            }
        }
    }
}
