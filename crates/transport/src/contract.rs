//! The graph's contract for what bulk transfers carry: the `kind` and the
//! `metadata` string of every `crl_msgs/BulkChunk`, as versioned structs with
//! one wire form each, written and read here and nowhere else.
//!
//! Why here: [`crate::names`] says which bulk topic carries what and
//! [`crate::bulk`] moves `metadata` as an opaque string; this module says what
//! that string means. Every node already depends on this crate, and
//! `continual` (no DDS) stays unaware of transfers.
//!
//! | topic | kind | metadata |
//! |---|---|---|
//! | `learner/online_actor` | [`KIND_WEIGHTS`] | [`WeightsMeta`] with `trained` set |
//! | `learner/distill_data` | [`KIND_DISTILL_BUFFER`] | [`DistillDataMeta`] |
//! | `distiller/offline_actor` | [`KIND_WEIGHTS`] | [`WeightsMeta`], `trained` unset |
//!
//! Wire form: a JSON object with `"schema": SCHEMA` and flat fields, e.g.
//! `{"schema":1,"tasks":["reach"],"version":1,"task":"reach","index":0}`.
//! Readers ignore fields they do not know (a new optional field keeps the
//! schema); a change of meaning bumps [`SCHEMA`]. Metadata without a schema
//! (written before it existed) or with another schema is a
//! [`ContractError`], never a panic: the receiver refuses the transfer and
//! keeps what it had.

use crate::error::ContractError;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// The metadata schema this version writes and reads.
pub const SCHEMA: u32 = 1;

/// `kind` of a transfer of actor or policy weights (safetensors bytes).
pub const KIND_WEIGHTS: &str = "weights/safetensors";

/// `kind` of a transfer of distillation data (`continual::distill::DistillSet` tensor file).
pub const KIND_DISTILL_BUFFER: &str = "distill/buffer";

/// `learner/switch_task`'s message while a train_task goal runs (the state
/// is in use): the caller waits and asks again.
pub const LEARNER_BUSY: &str = "busy: a train_task goal is running";

/// A task of the run's sequence: its name and its index in the sequence.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TaskRef {
    /// Task name.
    pub task: String,
    /// Index of the task in the run's sequence.
    pub index: u32,
}

/// Metadata of a weights transfer (online actor, deployable policy, offline actor).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WeightsMeta {
    /// Task name of each head, in head order.
    pub tasks: Vec<String>,
    /// Version counter of the sender (tasks done so far).
    pub version: u32,
    /// The task these weights were just trained on (the learner's transfers);
    /// `None` for the distiller's offline actor, which covers every head.
    pub trained: Option<TaskRef>,
}

/// Metadata of a distillation-data transfer.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DistillDataMeta {
    /// The task whose states the buffer holds.
    pub task: TaskRef,
    /// Version counter of the learner (the same as its online actor's for that task).
    pub version: u32,
}

#[derive(Serialize, Deserialize)]
struct WeightsWire {
    schema: u32,
    tasks: Vec<String>,
    version: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    task: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    index: Option<u32>,
}

#[derive(Serialize, Deserialize)]
struct DistillDataWire {
    schema: u32,
    task: String,
    index: u32,
    version: u32,
}

/// Checks the schema, then reads the wire struct.
fn parse<T: DeserializeOwned>(what: &'static str, metadata: &str) -> Result<T, ContractError> {
    let value: serde_json::Value =
        serde_json::from_str(metadata).map_err(|e| ContractError::NotJson { what, reason: e.to_string() })?;
    let Some(object) = value.as_object() else {
        return Err(ContractError::NotJson { what, reason: format!("found {value}") });
    };
    match object.get("schema") {
        None => return Err(ContractError::NoSchema { what, supported: SCHEMA }),
        Some(s) if s.as_u64() == Some(u64::from(SCHEMA)) => {}
        Some(s) => {
            let found = s.as_u64().unwrap_or(u64::MAX);
            return Err(ContractError::UnknownSchema { what, found, supported: SCHEMA });
        }
    }
    serde_json::from_value(value).map_err(|e| ContractError::Invalid { what, schema: SCHEMA, reason: e.to_string() })
}

fn write(wire: &impl Serialize) -> String {
    // Plain structs of strings and integers: serialising cannot fail.
    serde_json::to_string(wire).unwrap_or_default()
}

impl WeightsMeta {
    const WHAT: &'static str = "weights";

    /// The `metadata` string of the transfer.
    pub fn to_metadata(&self) -> String {
        write(&WeightsWire {
            schema: SCHEMA,
            tasks: self.tasks.clone(),
            version: self.version,
            task: self.trained.as_ref().map(|t| t.task.clone()),
            index: self.trained.as_ref().map(|t| t.index),
        })
    }

    /// Reads a transfer's `metadata` string.
    pub fn from_metadata(metadata: &str) -> Result<Self, ContractError> {
        let w: WeightsWire = parse(Self::WHAT, metadata)?;
        let trained = match (w.task, w.index) {
            (Some(task), Some(index)) => Some(TaskRef { task, index }),
            (None, None) => None,
            _ => {
                let reason = "`task` and `index` come together or not at all".into();
                return Err(ContractError::Invalid { what: Self::WHAT, schema: SCHEMA, reason });
            }
        };
        Ok(Self { tasks: w.tasks, version: w.version, trained })
    }
}

impl DistillDataMeta {
    const WHAT: &'static str = "distill data";

    /// The `metadata` string of the transfer.
    pub fn to_metadata(&self) -> String {
        write(&DistillDataWire {
            schema: SCHEMA,
            task: self.task.task.clone(),
            index: self.task.index,
            version: self.version,
        })
    }

    /// Reads a transfer's `metadata` string.
    pub fn from_metadata(metadata: &str) -> Result<Self, ContractError> {
        let w: DistillDataWire = parse(Self::WHAT, metadata)?;
        Ok(Self { task: TaskRef { task: w.task, index: w.index }, version: w.version })
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap
mod tests {
    use super::*;

    fn reach(index: u32) -> TaskRef {
        TaskRef { task: "reach".into(), index }
    }

    #[test]
    fn metadata_round_trips_in_its_wire_form() {
        let offline = WeightsMeta { tasks: vec!["reach".into(), "push".into()], version: 2, trained: None };
        assert_eq!(offline.to_metadata(), r#"{"schema":1,"tasks":["reach","push"],"version":2}"#);
        assert_eq!(WeightsMeta::from_metadata(&offline.to_metadata()).unwrap(), offline);
        let online = WeightsMeta { tasks: vec!["reach".into()], version: 1, trained: Some(reach(0)) };
        assert_eq!(online.to_metadata(), r#"{"schema":1,"tasks":["reach"],"version":1,"task":"reach","index":0}"#);
        assert_eq!(WeightsMeta::from_metadata(&online.to_metadata()).unwrap(), online);
        let data = DistillDataMeta { task: reach(3), version: 4 };
        assert_eq!(data.to_metadata(), r#"{"schema":1,"task":"reach","index":3,"version":4}"#);
        assert_eq!(DistillDataMeta::from_metadata(&data.to_metadata()).unwrap(), data);
    }

    #[test]
    fn unknown_fields_are_ignored_within_a_schema() {
        let m = WeightsMeta::from_metadata(r#"{"schema":1,"tasks":[],"version":0,"note":"x"}"#).unwrap();
        assert_eq!(m, WeightsMeta { tasks: vec![], version: 0, trained: None });
    }

    #[test]
    fn old_unknown_and_broken_metadata_are_errors_not_panics() {
        // What the nodes sent before the schema existed.
        let old = r#"{"tasks":["reach"],"version":1}"#;
        assert!(matches!(WeightsMeta::from_metadata(old), Err(ContractError::NoSchema { supported: 1, .. })));
        let e = WeightsMeta::from_metadata(r#"{"schema":2,"tasks":[],"version":0}"#).unwrap_err();
        assert_eq!(e, ContractError::UnknownSchema { what: "weights", found: 2, supported: 1 });
        assert!(e.to_string().contains("schema 2"), "{e}");
        assert!(matches!(WeightsMeta::from_metadata(r#"{"schema":"1"}"#), Err(ContractError::UnknownSchema { .. })));
        for bad in ["", "{not json", "[1]", "null"] {
            assert!(matches!(WeightsMeta::from_metadata(bad), Err(ContractError::NotJson { .. })), "{bad}");
        }
        for bad in [
            r#"{"schema":1,"version":1}"#,
            r#"{"schema":1,"tasks":["a"],"version":-1}"#,
            r#"{"schema":1,"tasks":["a"],"version":1,"task":"a"}"#,
        ] {
            assert!(matches!(WeightsMeta::from_metadata(bad), Err(ContractError::Invalid { .. })), "{bad}");
        }
        let e = DistillDataMeta::from_metadata(r#"{"schema":1,"task":"reach","version":1}"#).unwrap_err();
        assert!(matches!(e, ContractError::Invalid { what: "distill data", .. }), "{e}");
    }
}
