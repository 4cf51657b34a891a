//! The Foxglove WebSocket protocol, v1 (subprotocol `foxglove.websocket.v1`,
//! `foxglove/ws-protocol` docs/spec.md): the messages this server sends and
//! the client operations it reads. JSON messages carry an `op`; binary ones
//! start with a one-byte opcode, integers little-endian.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The subprotocol a client must offer in its handshake.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// Message encoding of every channel: ROS 2 CDR with its 4-byte encapsulation header.
pub const ENCODING: &str = "cdr";
/// Schema encoding: the `.msg` text with nested definitions appended, as MCAP's `ros2msg`.
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// The server's optional feature: binary Time messages (the graph's `/clock`).
pub const CAPABILITY_TIME: &str = "time";

/// Binary opcode of Message Data (server to client).
pub const OP_MESSAGE_DATA: u8 = 0x01;
/// Binary opcode of Time (server to client).
pub const OP_TIME: u8 = 0x02;

/// Sent first on every connection.
#[derive(Debug, Clone, Serialize)]
#[serde(rename_all = "camelCase")]
pub struct ServerInfo {
    pub op: &'static str,
    pub name: String,
    pub capabilities: Vec<&'static str>,
    pub supported_encodings: Vec<&'static str>,
    pub metadata: BTreeMap<String, String>,
    pub session_id: String,
}

impl ServerInfo {
    pub fn new(name: &str, time: bool, metadata: BTreeMap<String, String>, session_id: String) -> Self {
        ServerInfo {
            op: "serverInfo",
            name: name.to_string(),
            capabilities: if time { vec![CAPABILITY_TIME] } else { Vec::new() },
            // Only meaningful with client publishing or services, which this server does not offer.
            supported_encodings: Vec::new(),
            metadata,
            session_id,
        }
    }
}

/// One advertised channel: a topic with its type's schema.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(rename_all = "camelCase")]
pub struct Channel {
    pub id: u32,
    pub topic: String,
    pub encoding: &'static str,
    pub schema_name: String,
    pub schema: String,
    pub schema_encoding: &'static str,
}

impl Channel {
    /// The channel of `topic` carrying `type_name` (`pkg/msg/Type`); None for
    /// a type without a definition in `crl_msgs`.
    pub fn ros2(id: u32, topic: &str, type_name: &str) -> Option<Self> {
        Some(Channel {
            id,
            topic: topic.to_string(),
            encoding: ENCODING,
            schema_name: type_name.to_string(),
            schema: crl_msgs::definition(type_name)?.to_string(),
            schema_encoding: SCHEMA_ENCODING,
        })
    }
}

/// The Advertise message for `channels`.
pub fn advertise(channels: &[Channel]) -> String {
    serde_json::json!({ "op": "advertise", "channels": channels }).to_string()
}

/// Severity of a Status message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    Info = 0,
    Warning = 1,
    Error = 2,
}

/// A Status message (shown to the user by Foxglove).
pub fn status(level: Level, message: &str) -> String {
    serde_json::json!({ "op": "status", "level": level as u8, "message": message }).to_string()
}

/// One entry of a client's Subscribe.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "camelCase")]
pub struct Subscription {
    pub id: u32,
    pub channel_id: u32,
}

/// What a client's text message asks for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ClientOp {
    Subscribe(Vec<Subscription>),
    Unsubscribe(Vec<u32>),
    /// A well-formed operation this server does not offer (client publishing,
    /// parameters, services, ...): answered with a Status, nothing else.
    Unsupported(String),
}

/// Parses a client's text message; the error says what is wrong with it.
pub fn parse_client_op(text: &str) -> Result<ClientOp, String> {
    #[derive(Deserialize)]
    #[serde(rename_all = "camelCase")]
    struct Subscribe {
        subscriptions: Vec<Subscription>,
    }
    #[derive(Deserialize)]
    #[serde(rename_all = "camelCase")]
    struct Unsubscribe {
        subscription_ids: Vec<u32>,
    }
    let value: serde_json::Value = serde_json::from_str(text).map_err(|e| format!("not JSON: {e}"))?;
    let op = value.get("op").and_then(|o| o.as_str()).ok_or("no string field `op`")?.to_string();
    match op.as_str() {
        "subscribe" => serde_json::from_value::<Subscribe>(value)
            .map(|s| ClientOp::Subscribe(s.subscriptions))
            .map_err(|e| format!("subscribe: {e}")),
        "unsubscribe" => serde_json::from_value::<Unsubscribe>(value)
            .map(|u| ClientOp::Unsubscribe(u.subscription_ids))
            .map_err(|e| format!("unsubscribe: {e}")),
        _ => Ok(ClientOp::Unsupported(op)),
    }
}

/// A Message Data frame: opcode, subscription id, receive time (ns), payload.
pub fn message_data(subscription: u32, receive_nanos: u64, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(13 + payload.len());
    out.push(OP_MESSAGE_DATA);
    out.extend_from_slice(&subscription.to_le_bytes());
    out.extend_from_slice(&receive_nanos.to_le_bytes());
    out.extend_from_slice(payload);
    out
}

/// A Time frame: opcode, time (ns).
pub fn time(nanos: u64) -> Vec<u8> {
    let mut out = Vec::with_capacity(9);
    out.push(OP_TIME);
    out.extend_from_slice(&nanos.to_le_bytes());
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap
mod tests {
    use super::*;

    #[test]
    fn frames_are_laid_out_as_the_spec_says() {
        let f = message_data(7, 0x0102_0304_0506_0708, &[0, 1, 0, 0, 42]);
        assert_eq!(f[0], 0x01);
        assert_eq!(&f[1..5], &[7, 0, 0, 0]);
        assert_eq!(&f[5..13], &[8, 7, 6, 5, 4, 3, 2, 1]);
        assert_eq!(&f[13..], &[0, 1, 0, 0, 42]);
        assert_eq!(time(1_000_000_001), [&[2u8][..], &1_000_000_001u64.to_le_bytes()].concat());
    }

    #[test]
    fn client_operations_parse_and_malformed_ones_say_why() {
        assert_eq!(
            parse_client_op(r#"{"op":"subscribe","subscriptions":[{"id":0,"channelId":3},{"id":1,"channelId":5}]}"#),
            Ok(ClientOp::Subscribe(vec![Subscription { id: 0, channel_id: 3 }, Subscription { id: 1, channel_id: 5 }]))
        );
        assert_eq!(
            parse_client_op(r#"{"op":"unsubscribe","subscriptionIds":[0,1]}"#),
            Ok(ClientOp::Unsubscribe(vec![0, 1]))
        );
        assert_eq!(
            parse_client_op(r#"{"op":"setParameters","parameters":[]}"#),
            Ok(ClientOp::Unsupported("setParameters".into()))
        );
        assert!(parse_client_op("{").unwrap_err().contains("not JSON"));
        assert!(parse_client_op(r#"{"subscriptions":[]}"#).unwrap_err().contains("op"));
        assert!(parse_client_op(r#"{"op":"subscribe","subscriptions":[{"id":-1,"channelId":3}]}"#)
            .unwrap_err()
            .starts_with("subscribe:"));
    }

    #[test]
    fn channels_carry_the_ros2msg_definition_and_server_info_its_capabilities() {
        use crl_msgs::RosMessage;
        let t = crl_msgs::rosgraph_msgs::msg::Clock::TYPE_NAME;
        let c = Channel::ros2(4, "/clock", t).unwrap();
        assert!(c.schema.contains("builtin_interfaces/Time clock"), "{}", c.schema);
        let adv: serde_json::Value = serde_json::from_str(&advertise(&[c])).unwrap();
        assert_eq!(adv["channels"][0]["schemaName"], "rosgraph_msgs/msg/Clock");
        assert_eq!(adv["channels"][0]["schemaEncoding"], "ros2msg");
        assert_eq!(adv["channels"][0]["encoding"], "cdr");
        assert!(Channel::ros2(0, "/x", "nope/msg/Nope").is_none());
        let info = serde_json::to_value(ServerInfo::new("n", true, BTreeMap::new(), "s".into())).unwrap();
        assert_eq!(info["op"], "serverInfo");
        assert_eq!(info["capabilities"], serde_json::json!(["time"]));
        assert_eq!(info["sessionId"], "s");
    }
}
