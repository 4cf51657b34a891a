//! rosbag2 directories: `<dir>/metadata.yaml` next to `<dir>/<name>_0.mcap`
//! (and `<name>_1.mcap`, ... for a recording split by size or duration, each
//! file a complete MCAP with its own schemas and channels, as rosbag2 splits),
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
    mcap_file_name_at(dir, 0)
}

/// The `k`-th file of a split rosbag2 directory: `<dir name>_<k>.mcap`.
pub fn mcap_file_name_at(dir: &Path, k: usize) -> String {
    let name = dir.file_name().and_then(|n| n.to_str()).unwrap_or("recording");
    format!("{name}_{k}.mcap")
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
    metadata_yaml_files(&[(file_name.to_string(), info)])
}

/// The `metadata.yaml` text of a bag made of `files` (name inside the
/// directory, what it holds), in order: the bag's counts, start and duration
/// over all of them, each topic once with its count summed.
pub fn metadata_yaml_files(files: &[(String, &Info)]) -> Result<String> {
    let start = files.iter().filter_map(|(_, i)| i.start_nanos).min();
    let end = files.iter().filter_map(|(_, i)| i.end_nanos).max();
    let duration = match (start, end) {
        (Some(s), Some(e)) => e.saturating_sub(s),
        _ => 0,
    };
    let mut topics: Vec<TopicWithCount> = Vec::new();
    for (_, i) in files {
        for t in &i.topics {
            match topics.iter_mut().find(|x| x.topic_metadata.name == t.topic) {
                Some(x) => x.message_count += t.message_count,
                None => topics.push(TopicWithCount {
                    topic_metadata: TopicMetadata {
                        name: t.topic.clone(),
                        type_name: t.type_name.clone(),
                        serialization_format: t.message_encoding.clone(),
                        offered_qos_profiles: t.offered_qos_profiles.clone(),
                    },
                    message_count: t.message_count,
                }),
            }
        }
    }
    let m = MetadataFile {
        rosbag2_bagfile_information: BagInfo {
            version: METADATA_VERSION,
            storage_identifier: "mcap".into(),
            duration: Nanos { nanoseconds: duration },
            starting_time: Since { nanoseconds_since_epoch: start.unwrap_or(0) },
            message_count: files.iter().map(|(_, i)| i.message_count).sum(),
            topics_with_message_count: topics,
            compression_format: String::new(),
            compression_mode: String::new(),
            relative_file_paths: files.iter().map(|(n, _)| n.clone()).collect(),
            files: files
                .iter()
                .map(|(n, i)| FileInfo {
                    path: n.clone(),
                    starting_time: Since { nanoseconds_since_epoch: i.start_nanos.unwrap_or(0) },
                    duration: Nanos { nanoseconds: i.duration_nanos() },
                    message_count: i.message_count,
                })
                .collect(),
        },
    };
    Ok(serde_yaml_ng::to_string(&m)?)
}

/// Writes `dir/metadata.yaml` for the recording `info` describes (which must
/// lie in `dir`), with every other file of a split bag (`<name>_0.mcap`,
/// `<name>_1.mcap`, ... as far as they go) read from disk.
pub fn write_metadata(dir: &Path, info: &Info) -> Result<()> {
    let own = info.path.file_name().and_then(|n| n.to_str()).map(str::to_string).unwrap_or_else(|| mcap_file_name(dir));
    let mut others: Vec<(String, Info)> = Vec::new();
    for k in 0.. {
        let name = mcap_file_name_at(dir, k);
        let p = dir.join(&name);
        if !p.exists() {
            break;
        }
        if name != own {
            others.push((name, crate::info(&p)?));
        }
    }
    let mut files: Vec<(String, &Info)> = others.iter().map(|(n, i)| (n.clone(), i)).collect();
    files.push((own, info));
    // File order: by the index in the name (`_<k>.mcap`), a file named otherwise last.
    let index = |n: &str| n.rsplit_once('_').and_then(|(_, k)| k.strip_suffix(".mcap")?.parse::<usize>().ok());
    files.sort_by_key(|(n, _)| index(n).unwrap_or(usize::MAX));
    write_metadata_files(dir, &files)
}

/// Writes `dir/metadata.yaml` for the bag made of `files` (see [`metadata_yaml_files`]).
pub fn write_metadata_files(dir: &Path, files: &[(String, &Info)]) -> Result<()> {
    let path = dir.join("metadata.yaml");
    std::fs::write(&path, metadata_yaml_files(files)?).at(&path)
}

/// The MCAP files of a rosbag2 directory, in order: those `metadata.yaml`
/// lists, or without one (a recorder that was killed) `<name>_0.mcap`,
/// `<name>_1.mcap`, ... as far as they go; empty when neither exists.
pub fn files_of(dir: &Path) -> Result<Vec<std::path::PathBuf>> {
    let meta = dir.join("metadata.yaml");
    if meta.exists() {
        let text = std::fs::read_to_string(&meta).at(&meta)?;
        let m: MetadataFile = serde_yaml_ng::from_str(&text)?;
        return Ok(m.rosbag2_bagfile_information.relative_file_paths.iter().map(|f| dir.join(f)).collect());
    }
    Ok((0..).map(|k| dir.join(mcap_file_name_at(dir, k))).take_while(|p| p.exists()).collect())
}
