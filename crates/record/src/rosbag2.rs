//! rosbag2 directories: `<dir>/metadata.yaml` next to `<dir>/<name>_0.mcap`,
//! in the metadata format `ros2 bag info` (Humble, Jazzy) and `rosbags` read.
//!
//! We write metadata version 5 (Humble's): per-topic `offered_qos_profiles`
//! as the YAML string also stored in the MCAP channel metadata, per-file
//! metadata, and empty rosbag2 compression fields (zstd compression happens
//! inside the MCAP chunks, which rosbag2 calls storage-level, not file- or
//! message-level, compression). Later distributions read version 5.

use crate::error::IoContext;
use crate::{Info, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Metadata version written (rosbag2 Humble).
pub const METADATA_VERSION: u32 = 5;

/// The MCAP file name inside a rosbag2 directory: `<dir name>_0.mcap`.
pub fn mcap_file_name(dir: &Path) -> String {
    let name = dir.file_name().and_then(|n| n.to_str()).unwrap_or("recording");
    format!("{name}_0.mcap")
}

#[derive(Debug, Serialize, Deserialize)]
struct Nanos {
    nanoseconds: u64,
}
#[derive(Debug, Serialize, Deserialize)]
struct Since {
    nanoseconds_since_epoch: u64,
}
#[derive(Debug, Serialize, Deserialize)]
struct TopicMetadata {
    name: String,
    #[serde(rename = "type")]
    type_name: String,
    serialization_format: String,
    offered_qos_profiles: String,
}
#[derive(Debug, Serialize, Deserialize)]
struct TopicWithCount {
    topic_metadata: TopicMetadata,
    message_count: u64,
}
#[derive(Debug, Serialize, Deserialize)]
struct FileInfo {
    path: String,
    starting_time: Since,
    duration: Nanos,
    message_count: u64,
}
#[derive(Debug, Serialize, Deserialize)]
struct BagInfo {
    version: u32,
    storage_identifier: String,
    duration: Nanos,
    starting_time: Since,
    message_count: u64,
    topics_with_message_count: Vec<TopicWithCount>,
    compression_format: String,
    compression_mode: String,
    relative_file_paths: Vec<String>,
    files: Vec<FileInfo>,
}
#[derive(Debug, Serialize, Deserialize)]
struct MetadataFile {
    rosbag2_bagfile_information: BagInfo,
}

/// The `metadata.yaml` text describing the single MCAP file `info` describes.
pub fn metadata_yaml(file_name: &str, info: &Info) -> Result<String> {
    let start = info.start_nanos.unwrap_or(0);
    let duration = info.duration_nanos();
    let m = MetadataFile {
        rosbag2_bagfile_information: BagInfo {
            version: METADATA_VERSION,
            storage_identifier: "mcap".into(),
            duration: Nanos { nanoseconds: duration },
            starting_time: Since { nanoseconds_since_epoch: start },
            message_count: info.message_count,
            topics_with_message_count: info
                .topics
                .iter()
                .map(|t| TopicWithCount {
                    topic_metadata: TopicMetadata {
                        name: t.topic.clone(),
                        type_name: t.type_name.clone(),
                        serialization_format: t.message_encoding.clone(),
                        offered_qos_profiles: t.offered_qos_profiles.clone(),
                    },
                    message_count: t.message_count,
                })
                .collect(),
            compression_format: String::new(),
            compression_mode: String::new(),
            relative_file_paths: vec![file_name.into()],
            files: vec![FileInfo {
                path: file_name.into(),
                starting_time: Since { nanoseconds_since_epoch: start },
                duration: Nanos { nanoseconds: duration },
                message_count: info.message_count,
            }],
        },
    };
    Ok(serde_yaml_ng::to_string(&m)?)
}

/// Writes `dir/metadata.yaml` for the recording `info` describes (which must lie in `dir`).
pub fn write_metadata(dir: &Path, info: &Info) -> Result<()> {
    let name =
        info.path.file_name().and_then(|n| n.to_str()).map(str::to_string).unwrap_or_else(|| mcap_file_name(dir));
    let path = dir.join("metadata.yaml");
    std::fs::write(&path, metadata_yaml(&name, info)?).at(&path)
}
