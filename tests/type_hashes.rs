//! REP-2011 type hashes (`crl_msgs::RosMessage::TYPE_HASH`, computed by
//! msgs/build.rs) against rosbags, an independent implementation
//! (`tests/python/type_hashes.py`):
//!
//! - every standard type the graph mirrors in `msgs/deps/` that ROS 2 Jazzy
//!   has hashes to Jazzy's own hash (Jazzy's definitions, as rosbags ships
//!   them: so our copies of the definitions match too);
//! - every message and action type (crl_msgs' own included) hashes to what
//!   rosbags computes from our definition.
//!
//! Service request/response parts are left out: rosbags registers only
//! `pkg/msg/T` and `pkg/action/T` names.

use anyhow::{Context, Result};
use crl_msgs::{RosMessage, ALL_TYPES};
use crl_tests::run_python;

#[test]
fn type_hashes_match_ros2_jazzy_and_an_independent_implementation() -> Result<()> {
    let types: Vec<serde_json::Value> = ALL_TYPES
        .iter()
        .filter(|(n, _, _)| !n.contains("/srv/"))
        .map(|(n, _, d)| serde_json::json!({"name": n, "definition": d}))
        .collect();
    let dir = tempfile::tempdir()?;
    let input = dir.path().join("types.json");
    std::fs::write(&input, serde_json::to_vec(&types)?)?;
    let out: serde_json::Value =
        serde_json::from_str(&run_python("type_hashes.py", &[input.to_str().context("path")?])?)?;
    let mut jazzy = Vec::new();
    for (name, _, _) in ALL_TYPES.iter().filter(|(n, _, _)| !n.contains("/srv/")) {
        let ours = crl_msgs::type_hash(name).context("no hash")?;
        assert!(ours.starts_with("RIHS01_") && ours.len() == 71, "{name}: {ours}");
        let theirs = &out[*name];
        assert_eq!(theirs["from_definition"].as_str(), Some(ours), "{name}: rosbags from our definition");
        if let Some(j) = theirs["jazzy"].as_str() {
            assert_eq!(j, ours, "{name}: ROS 2 Jazzy's hash");
            jazzy.push(*name);
        }
    }
    // The standard types the graph uses, each checked against Jazzy.
    for t in [
        "builtin_interfaces/msg/Time",
        "std_msgs/msg/Header",
        "sensor_msgs/msg/JointState",
        "sensor_msgs/msg/CompressedImage",
        "geometry_msgs/msg/PoseStamped",
        "rosgraph_msgs/msg/Clock",
        "lifecycle_msgs/msg/TransitionEvent",
        "rcl_interfaces/msg/ParameterEvent",
        "rcl_interfaces/msg/ParameterDescriptor",
        "rcl_interfaces/msg/ParameterType",
        "geometry_msgs/msg/TwistStamped",
        "tf2_msgs/msg/TFMessage",
    ] {
        assert!(jazzy.contains(&t), "{t} was not checked against Jazzy: {jazzy:?}");
    }
    // A known value, as ROS 2 Jazzy publishes it.
    assert_eq!(
        crl_msgs::rosgraph_msgs::msg::Clock::TYPE_HASH,
        "RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564"
    );
    eprintln!("{} types hashed, {} checked against Jazzy", types.len(), jazzy.len());
    Ok(())
}
