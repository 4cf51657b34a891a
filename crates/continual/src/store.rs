//! Named f32 tensors in one safetensors file (checkpoint pieces: buffers,
//! Fisher vectors, optimiser-free state) with atomic writes.

use std::collections::BTreeMap;
use std::path::Path;

use rl::weights::{self, Group, Loaded};
use rl::ParamSpec;

use crate::error::{Error, Result};
use crate::expert_buffer::{ExpertBuffer, TaskStore};

/// Tensors to write.
#[derive(Debug, Default)]
pub struct TensorFile {
    entries: Vec<(String, Vec<usize>, Vec<f32>)>,
    /// String metadata.
    pub meta: BTreeMap<String, String>,
}

impl TensorFile {
    /// Adds a tensor.
    pub fn add(&mut self, name: impl Into<String>, shape: Vec<usize>, data: &[f32]) {
        self.entries.push((name.into(), shape, data.to_vec()));
    }

    /// Serialises to safetensors bytes.
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        let specs: Vec<Vec<ParamSpec>> = self
            .entries
            .iter()
            .map(|(n, s, _)| vec![ParamSpec { name: n.clone(), shape: s.clone(), offset: 0 }])
            .collect();
        let groups: Vec<Group<'_>> =
            self.entries.iter().zip(&specs).map(|((_, _, v), s)| Group { prefix: "", specs: s, values: v }).collect();
        Ok(weights::to_bytes(&groups, self.meta.clone())?)
    }

    /// Writes atomically (temp file + rename).
    pub fn write(&self, path: &Path) -> Result<()> {
        write_atomic(path, &self.to_bytes()?)
    }
}

/// Writes `bytes` to `path` via a temporary file, fsync and a rename (then
/// an fsync of the folder), so neither a crash nor a power cut leaves a
/// half-written file under the final name.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write as _;
    let tmp = path.with_extension("partial");
    let mut f = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
    f.write_all(bytes).and_then(|()| f.sync_all()).map_err(|e| Error::io(&tmp, e))?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        // The rename itself reaches the disk with the folder's entry.
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
    }
    Ok(())
}

/// Reads a file written by [`TensorFile::write`].
pub fn read(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| Error::io(path, e))
}

/// Stores an expert buffer's tasks under `prefix`.
pub fn add_buffer(f: &mut TensorFile, prefix: &str, b: &ExpertBuffer) {
    let heads: Vec<String> = b.tasks.iter().map(|t| format!("{}:{}", t.task, t.head)).collect();
    f.meta.insert(format!("{prefix}.heads"), heads.join(","));
    f.meta.insert(format!("{prefix}.dims"), format!("{},{},{}", b.obs_dim(), b.act_dim(), b.per_task));
    for t in &b.tasks {
        let n = t.obs.len() / b.obs_dim();
        f.add(format!("{prefix}.{}.obs", t.task), vec![n, b.obs_dim()], &t.obs);
        f.add(format!("{prefix}.{}.mean", t.task), vec![n, b.act_dim()], &t.mean);
        f.add(format!("{prefix}.{}.log_std", t.task), vec![n, b.act_dim()], &t.log_std);
    }
}

/// Reads an expert buffer stored by [`add_buffer`].
pub fn load_buffer(l: &Loaded<'_>, prefix: &str) -> Result<ExpertBuffer> {
    let dims: Vec<usize> = l
        .meta(&format!("{prefix}.dims"))?
        .split(',')
        .map(|s| s.parse().map_err(|_| Error::State(format!("{prefix}.dims: {s:?}"))))
        .collect::<Result<_>>()?;
    let [o, a, per] = dims[..] else { return Err(Error::State(format!("{prefix}.dims: {dims:?}"))) };
    let mut b = ExpertBuffer::new(o, a, per);
    let heads = l.meta(&format!("{prefix}.heads"))?;
    for h in heads.split(',').filter(|s| !s.is_empty()) {
        let bad = || Error::State(format!("{prefix}.heads: {h:?}"));
        let (task, head) = h.split_once(':').ok_or_else(bad)?;
        let (task, head): (usize, usize) = (task.parse().map_err(|_| bad())?, head.parse().map_err(|_| bad())?);
        let name = format!("{prefix}.{task}.obs");
        let rows = tensor_rows(l, &name, o)?;
        b.insert(TaskStore {
            task,
            head,
            obs: l.tensor(&name, &[rows, o])?,
            mean: l.tensor(&format!("{prefix}.{task}.mean"), &[rows, a])?,
            log_std: l.tensor(&format!("{prefix}.{task}.log_std"), &[rows, a])?,
        })?;
    }
    Ok(b)
}

/// Rows of a 2-D tensor with `cols` columns.
pub fn tensor_rows(l: &Loaded<'_>, name: &str, cols: usize) -> Result<usize> {
    // The shape is not exposed directly; probe with a wrong shape and read it from the error.
    match l.tensor(name, &[0, cols]) {
        Ok(_) => Ok(0),
        Err(rl::RlError::ShapeMismatch { found, .. }) if found.len() == 2 && found[1] == cols => Ok(found[0]),
        Err(e) => Err(e.into()),
    }
}

/// Reads a 1-D tensor of unknown length.
pub fn vector(l: &Loaded<'_>, name: &str) -> Result<Vec<f32>> {
    match l.tensor(name, &[0]) {
        Ok(v) => Ok(v),
        Err(rl::RlError::ShapeMismatch { found, .. }) if found.len() == 1 => Ok(l.tensor(name, &found)?),
        Err(e) => Err(e.into()),
    }
}

/// Reads a 2-D tensor with `cols` columns and any number of rows.
pub fn vector_2d(l: &Loaded<'_>, name: &str, cols: usize) -> Result<Vec<f32>> {
    let rows = tensor_rows(l, name, cols)?;
    Ok(l.tensor(name, &[rows, cols])?)
}
