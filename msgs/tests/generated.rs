//! The generated types: names, definitions, defaults and CDR layout.
use crl_msgs::crl_msgs::msg::{Action, BulkChunk, Observation};
use crl_msgs::crl_msgs::srv::SwitchTask_Request;
use crl_msgs::geometry_msgs::msg::Quaternion;
use crl_msgs::{from_cdr, to_cdr, RosMessage};

#[test]
fn names_follow_ros2_conventions() {
    assert_eq!(Observation::TYPE_NAME, "crl_msgs/msg/Observation");
    assert_eq!(Observation::DDS_TYPE_NAME, "crl_msgs::msg::dds_::Observation_");
    assert_eq!(SwitchTask_Request::DDS_TYPE_NAME, "crl_msgs::srv::dds_::SwitchTask_Request_");
    assert_eq!(<crl_msgs::crl_msgs::action::TrainTask_Goal as RosMessage>::TYPE_NAME, "crl_msgs/action/TrainTask_Goal");
}

#[test]
fn definitions_append_nested_types_once() {
    let d = Observation::DEFINITION;
    assert!(d.starts_with("# One observation"), "{d}");
    let sep = "=".repeat(80);
    assert!(d.contains(&format!("{sep}\nMSG: std_msgs/Header\n")), "{d}");
    assert!(d.contains(&format!("{sep}\nMSG: builtin_interfaces/Time\n")), "{d}");
    assert_eq!(d.matches("MSG: ").count(), 2);
    assert_eq!(crl_msgs::definition("crl_msgs/Observation"), Some(d));
}

#[test]
fn defaults_come_from_the_msg_files() {
    assert_eq!(Quaternion::default().w, 1.0);
    assert_eq!(Quaternion::default().x, 0.0);
}

#[test]
fn cdr_layout_matches_the_standard() {
    // Time{sec=1, nanosec=2}: encapsulation CDR_LE, then two 4-byte LE integers.
    let t = crl_msgs::builtin_interfaces::msg::Time { sec: 1, nanosec: 2 };
    assert_eq!(to_cdr(&t).expect("cdr"), vec![0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0]);
    // A string is a u32 length including the NUL, the bytes, and the NUL.
    let a = Action { source: "p".into(), ..Default::default() };
    let bytes = to_cdr(&a).expect("cdr");
    let back: Action = from_cdr(&bytes).expect("decode");
    assert_eq!(back, a);
}

#[test]
fn round_trip_of_every_field_kind() {
    let o = Observation {
        task: "push".into(),
        episode: 3,
        step: 17,
        observation: (0..39).map(|i| i as f64 * 0.5).collect(),
        reward: 1.25,
        success: true,
        truncated: false,
        ..Default::default()
    };
    let back: Observation = from_cdr(&to_cdr(&o).expect("cdr")).expect("decode");
    assert_eq!(back, o);
    let c = BulkChunk { sha256: [7; 32], data: vec![1, 2, 3], count: 2, ..Default::default() };
    let back: BulkChunk = from_cdr(&to_cdr(&c).expect("cdr")).expect("decode");
    assert_eq!(back, c);
}

/// `uint8[]` goes through serde as one byte string (`crl_msgs::octets`); the
/// CDR must be byte for byte what an element-by-element `sequence<octet>`
/// gives (what Cyclone DDS and rosbag2 write), both ways.
#[test]
fn octet_sequences_keep_the_cdr_of_a_sequence() {
    #[derive(serde::Serialize, serde::Deserialize, PartialEq, Debug)]
    struct ElementWise {
        transfer_id: String,
        kind: String,
        metadata: String,
        index: u32,
        count: u32,
        total_bytes: u64,
        sha256: [u8; 32],
        data: Vec<u8>,
    }
    type Le = byteorder::LittleEndian;
    // Odd string lengths, so the sequence's u32 length needs padding.
    let c = BulkChunk {
        transfer_id: "t".into(),
        kind: "ab".into(),
        metadata: "{}x".into(),
        index: 1,
        count: 2,
        total_bytes: 5,
        sha256: [9; 32],
        data: vec![1, 2, 3, 250, 0],
    };
    let e = ElementWise {
        transfer_id: c.transfer_id.clone(),
        kind: c.kind.clone(),
        metadata: c.metadata.clone(),
        index: c.index,
        count: c.count,
        total_bytes: c.total_bytes,
        sha256: c.sha256,
        data: c.data.clone(),
    };
    let fast = to_cdr(&c).expect("cdr");
    let slow = cdr_encoding::to_vec::<_, Le>(&e).expect("cdr");
    assert_eq!(fast[4..], slow[..]);
    let back: BulkChunk = from_cdr(&[&crl_msgs::CDR_LE[..], &slow].concat()).expect("decode");
    assert_eq!(back, c);
    let (back, _) = cdr_encoding::from_bytes::<ElementWise, Le>(&fast[4..]).expect("decode");
    assert_eq!(back, e);
    // Big-endian peers too.
    let be = cdr_encoding::to_vec::<_, byteorder::BigEndian>(&e).expect("cdr");
    assert_eq!(from_cdr::<BulkChunk>(&[&[0, 0, 0, 0][..], &be].concat()).expect("decode"), c);
    // A truncated byte string is an error.
    assert!(from_cdr::<BulkChunk>(&fast[..fast.len() - 1]).is_err());
}

#[test]
fn malformed_bytes_are_errors_not_panics() {
    assert!(from_cdr::<Observation>(&[0, 1]).is_err());
    assert!(from_cdr::<Observation>(&[0, 9, 0, 0, 1, 2]).is_err());
    let mut bytes = to_cdr(&Observation { observation: vec![1.0; 39], ..Default::default() }).expect("cdr");
    bytes.truncate(bytes.len() / 2);
    assert!(from_cdr::<Observation>(&bytes).is_err());
}

#[test]
fn every_type_is_listed() {
    let names: Vec<&str> = crl_msgs::ALL_TYPES.iter().map(|t| t.0).collect();
    for n in [
        "crl_msgs/msg/Observation",
        "crl_msgs/srv/Act_Response",
        "sensor_msgs/msg/JointState",
        "geometry_msgs/msg/PoseStamped",
    ] {
        assert!(names.contains(&n), "{n} missing");
    }
}
