//! Flat parameter vectors in and out as safetensors bytes, with name, shape
//! and dtype validation.

use std::collections::{BTreeMap, HashMap};

use safetensors::tensor::{Dtype, TensorView};
use safetensors::SafeTensors;

use crate::nn::ParamSpec;
use crate::{Result, RlError};

/// One named group of tensors: a prefix, the specs and the values.
#[derive(Debug)]
pub struct Group<'a> {
    /// Prefix joined to each spec name with a dot (e.g. `actor`).
    pub prefix: &'a str,
    /// Tensor layout.
    pub specs: &'a [ParamSpec],
    /// Flat values.
    pub values: &'a [f32],
}

fn full_name(prefix: &str, name: &str) -> String {
    if prefix.is_empty() {
        name.to_string()
    } else {
        format!("{prefix}.{name}")
    }
}

/// Serialises groups (plus string metadata) to safetensors bytes.
pub fn to_bytes(groups: &[Group<'_>], metadata: BTreeMap<String, String>) -> Result<Vec<u8>> {
    let mut bytes: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
    for g in groups {
        for s in g.specs {
            let vals = &g.values[s.offset..s.offset + s.len()];
            let mut b = Vec::with_capacity(vals.len() * 4);
            for v in vals {
                b.extend_from_slice(&v.to_le_bytes());
            }
            bytes.push((full_name(g.prefix, &s.name), s.shape.clone(), b));
        }
    }
    let views = bytes
        .iter()
        .map(|(n, shape, b)| Ok((n.clone(), TensorView::new(Dtype::F32, shape.clone(), b)?)))
        .collect::<Result<Vec<_>>>()?;
    let meta: HashMap<String, String> = metadata.into_iter().collect();
    let bytes = safetensors::serialize(views, Some(meta))?;
    Ok(canonical_header(bytes))
}

/// safetensors writes the metadata map in `HashMap` order, so the same weights
/// could give different bytes; rewrite the JSON header with sorted keys (same
/// length, same padding) so equal weights give equal files.
fn canonical_header(mut bytes: Vec<u8>) -> Vec<u8> {
    fn sorted(v: serde_json::Value) -> serde_json::Value {
        match v {
            serde_json::Value::Object(m) => {
                let b: std::collections::BTreeMap<String, serde_json::Value> =
                    m.into_iter().map(|(k, v)| (k, sorted(v))).collect();
                serde_json::to_value(b).unwrap_or(serde_json::Value::Null)
            }
            other => other,
        }
    }
    let Some(len) = bytes.get(..8).map(|b| u64::from_le_bytes(b.try_into().unwrap_or([0; 8])) as usize) else {
        return bytes;
    };
    let Some(header) = bytes.get(8..8 + len) else { return bytes };
    let Ok(v) = serde_json::from_slice::<serde_json::Value>(header) else { return bytes };
    // Serialise the sorted tree key by key (independent of serde_json's map type).
    fn write(v: &serde_json::Value, out: &mut String) {
        match v {
            serde_json::Value::Object(m) => {
                let mut keys: Vec<&String> = m.keys().collect();
                keys.sort();
                out.push('{');
                for (i, k) in keys.iter().enumerate() {
                    if i > 0 {
                        out.push(',');
                    }
                    out.push_str(&serde_json::Value::String((*k).clone()).to_string());
                    out.push(':');
                    write(&m[*k], out);
                }
                out.push('}');
            }
            other => out.push_str(&other.to_string()),
        }
    }
    let mut text = String::new();
    write(&sorted(v), &mut text);
    if text.len() > len {
        return bytes;
    }
    let mut new_header = text.into_bytes();
    new_header.resize(len, b' ');
    bytes[8..8 + len].copy_from_slice(&new_header);
    bytes
}

/// Parsed safetensors bytes.
#[derive(Debug)]
pub struct Loaded<'a> {
    st: SafeTensors<'a>,
    /// String metadata.
    pub metadata: BTreeMap<String, String>,
}

impl<'a> Loaded<'a> {
    /// Parses bytes.
    pub fn parse(bytes: &'a [u8]) -> Result<Self> {
        let (_, meta) = SafeTensors::read_metadata(bytes)?;
        let metadata = meta.metadata().clone().unwrap_or_default().into_iter().collect();
        Ok(Self { st: SafeTensors::deserialize(bytes)?, metadata })
    }

    /// A metadata value, or a typed error naming it.
    pub fn meta(&self, key: &str) -> Result<&str> {
        self.metadata.get(key).map(|s| s.as_str()).ok_or_else(|| RlError::Metadata(format!("key `{key}` missing")))
    }

    /// Names of all tensors, sorted.
    pub fn names(&self) -> Vec<String> {
        let mut v: Vec<String> = self.st.names().into_iter().map(|s| s.to_string()).collect();
        v.sort();
        v
    }

    /// Reads one tensor, checking dtype and shape.
    pub fn tensor(&self, name: &str, shape: &[usize]) -> Result<Vec<f32>> {
        let t = self.st.tensor(name).map_err(|_| RlError::MissingTensor { name: name.to_string() })?;
        if t.dtype() != Dtype::F32 {
            return Err(RlError::DtypeMismatch { name: name.to_string(), found: format!("{:?}", t.dtype()) });
        }
        if t.shape() != shape {
            return Err(RlError::ShapeMismatch {
                name: name.to_string(),
                expected: shape.to_vec(),
                found: t.shape().to_vec(),
            });
        }
        Ok(t.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
    }

    /// Fills each group's values from the file, validating every tensor.
    /// With `exact`, tensors in the file that no group names are an error.
    pub fn fill(&self, groups: &mut [(&str, &[ParamSpec], &mut [f32])], exact: bool) -> Result<()> {
        let mut expected = std::collections::BTreeSet::new();
        // Validate everything before writing anything, so a bad file changes nothing.
        let mut staged = Vec::new();
        for (prefix, specs, _) in groups.iter() {
            for s in specs.iter() {
                let n = full_name(prefix, &s.name);
                staged.push(self.tensor(&n, &s.shape)?);
                expected.insert(n);
            }
        }
        if exact {
            if let Some(extra) = self.names().into_iter().find(|n| !expected.contains(n)) {
                return Err(RlError::UnexpectedTensor { name: extra });
            }
        }
        let mut it = staged.into_iter();
        for (_, specs, values) in groups.iter_mut() {
            for s in specs.iter() {
                if let Some(v) = it.next() {
                    values[s.offset..s.offset + s.len()].copy_from_slice(&v);
                }
            }
        }
        Ok(())
    }
}

/// Specs for a single vector tensor, used for small state (log alpha, PPO log std).
pub fn vector_spec(name: &str, len: usize) -> Vec<ParamSpec> {
    vec![ParamSpec { name: name.to_string(), shape: vec![len], offset: 0 }]
}

/// A part of a learner's networks. Loading another learner's networks with
/// some parts left at this learner's own fresh initialisation is a partial
/// reset (the paper's ablation of R&D's reset: only the actor, or only the
/// critic, re-initialised at the task switch).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NetPart {
    /// The policy: SAC's actor (mean and log-std heads), PPO's policy mean
    /// network with its learned log std.
    Actor,
    /// The value side: SAC's two critics and their target critics; PPO's
    /// value function (with its learned std).
    Critic,
    /// PPO's learned log std alone (a part of [`NetPart::Actor`]); SAC has
    /// none (its log std is an output of the actor's heads).
    LogStd,
}

impl NetPart {
    /// Its name in configs (`actor`, `critic`, `log_std`).
    pub fn name(self) -> &'static str {
        match self {
            NetPart::Actor => "actor",
            NetPart::Critic => "critic",
            NetPart::LogStd => "log_std",
        }
    }
}
