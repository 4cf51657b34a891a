//! The method's state on disk: one layout for the in-process runner's
//! `checkpoint/` and the graph nodes' state folders (the learner node keeps
//! its [`MethodState`], the distiller node its [`Distiller`]).
//!
//! A state folder holds `learner.safetensors` + `learner.json` (the online
//! agent with its optimiser and counters), `offline.safetensors` (R&D's
//! offline actor), `kb.safetensors` (P&C's knowledge base) and
//! `extra.safetensors` (expert and BC buffers, the distiller's Adam, EWC's
//! Fisher and anchor, P&C's counters). Every file is written with
//! [`store::write_atomic`] (write, fsync, rename) into a `.partial` folder
//! that [`swap_in`] renames into place, so a crash never leaves a mixed state.

use std::path::Path;

use crate::config::Method;
use crate::distill::Distiller;
use crate::error::{Error, Result};
use crate::method::MethodState;
use crate::regularizers::Ewc;
use crate::store::{self, TensorFile};

/// A state file that does not parse: the error names it (the file is left
/// as it is; nothing resumes from it).
pub fn corrupt<E: std::fmt::Display>(path: &Path) -> impl FnOnce(E) -> Error + '_ {
    move |e| Error::State(format!("checkpoint file {} is damaged: {e}", path.display()))
}

/// A fresh `<dir>.partial` folder to write a new state into.
pub fn partial(dir: &Path) -> Result<std::path::PathBuf> {
    let tmp = dir.with_extension("partial");
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).map_err(|e| Error::io(&tmp, e))?;
    Ok(tmp)
}

/// Puts the finished folder `tmp` in the place of `dir` (the old state is
/// renamed away first and removed after, so `dir` is always whole).
pub fn swap_in(tmp: &Path, dir: &Path) -> Result<()> {
    let old = dir.with_extension("old");
    let _ = std::fs::remove_dir_all(&old);
    if dir.exists() {
        std::fs::rename(dir, &old).map_err(|e| Error::io(dir, e))?;
    }
    std::fs::rename(tmp, dir).map_err(|e| Error::io(dir, e))?;
    if let Some(parent) = dir.parent().filter(|d| !d.as_os_str().is_empty()) {
        if let Ok(d) = std::fs::File::open(parent) {
            let _ = d.sync_all();
        }
    }
    let _ = std::fs::remove_dir_all(&old);
    Ok(())
}

/// `<root>/after_<k>`: a node's state after k tasks (the graph's learner
/// and distiller keep theirs so).
pub fn after_dir(root: &Path, k: usize) -> std::path::PathBuf {
    root.join(format!("after_{k}"))
}

/// The largest k with a whole `after_<k>/` in `root` (one that holds `marker`,
/// the file its node writes last).
pub fn newest_after(root: &Path, marker: &str) -> Option<usize> {
    std::fs::read_dir(root)
        .ok()?
        .filter_map(|e| e.ok()?.file_name().to_str()?.strip_prefix("after_")?.parse().ok())
        .filter(|&k| after_dir(root, k).join(marker).exists())
        .max()
}

/// Reads `<root>/after_<k>/<marker>`, the node's own record of that state
/// (`completed`: the tasks it says it holds, which must be `k`).
pub fn read_after<T: serde::de::DeserializeOwned>(
    root: &Path,
    k: usize,
    marker: &str,
    completed: impl Fn(&T) -> usize,
) -> Result<T> {
    let dir = after_dir(root, k);
    let p = dir.join(marker);
    let bytes = std::fs::read(&p).map_err(|e| {
        Error::State(format!("the state after task {} ({}) is not kept here: {e}", k.saturating_sub(1), dir.display()))
    })?;
    let t: T = serde_json::from_slice(&bytes).map_err(corrupt(&p))?;
    if completed(&t) != k {
        return Err(Error::State(format!("{}: holds the state after {} tasks, not {k}", p.display(), completed(&t))));
    }
    Ok(t)
}

/// Removes the `after_<j>/` older than `after_<k-1>/` (a task is redone at
/// most from the state before the one in progress).
pub fn prune_after(root: &Path, k: usize) {
    for j in 0..k.saturating_sub(1) {
        let _ = std::fs::remove_dir_all(after_dir(root, j));
    }
}

/// Adds R&D's distiller (offline actor file, expert buffer, Adam) to a state folder.
pub fn save_distiller(d: &Distiller, dir: &Path, extra: &mut TensorFile) -> Result<()> {
    store::write_atomic(&dir.join("offline.safetensors"), &d.offline.to_safetensors()?)?;
    store::add_buffer(extra, "expert", &d.expert);
    extra.add("distill_opt.m", vec![d.opt.m.len()], &d.opt.m);
    extra.add("distill_opt.v", vec![d.opt.v.len()], &d.opt.v);
    extra.meta.insert("distill_opt.t".into(), d.opt.t.to_string());
    extra.meta.insert("distill_opt.head_t".into(), serde_json::to_string(&d.opt.head_t)?);
    Ok(())
}

/// Restores what [`save_distiller`] stored, after `completed` tasks.
pub fn load_distiller(d: &mut Distiller, dir: &Path, extra: &rl::weights::Loaded, completed: usize) -> Result<()> {
    let path = dir.join("offline.safetensors");
    d.offline.load_safetensors(&store::read(&path)?).map_err(corrupt(&path))?;
    d.expert = store::load_buffer(extra, "expert")?;
    d.heads_done = (0..completed).collect();
    // Checkpoints from before the distiller kept its Adam have none: start it fresh.
    if let (Ok(m), Ok(v), Ok(t)) =
        (store::vector(extra, "distill_opt.m"), store::vector(extra, "distill_opt.v"), extra.meta("distill_opt.t"))
    {
        if m.len() != d.opt.m.len() || v.len() != d.opt.v.len() {
            return Err(Error::State("checkpoint: distiller optimiser has the wrong size".into()));
        }
        d.opt.m = m;
        d.opt.v = v;
        d.opt.t = t.parse().map_err(|_| Error::State("distill_opt.t".into()))?;
        // Checkpoints from before the per-head step counts: every head took every step.
        let head_t = match extra.meta("distill_opt.head_t") {
            Ok(h) => Some(serde_json::from_str(h).map_err(|_| Error::State("distill_opt.head_t".into()))?),
            Err(_) => None,
        };
        d.opt.set_head_steps_or_shared(head_t).map_err(|e| Error::State(format!("distill_opt.head_t: {e}")))?;
    }
    Ok(())
}

/// Writes `extra` with the marker every state file carries (a tensor-less
/// safetensors file does not parse back).
fn write_extra(mut extra: TensorFile, dir: &Path) -> Result<()> {
    extra.add("format", vec![1], &[1.0]);
    extra.write(&dir.join("extra.safetensors"))
}

/// A state folder's `extra.safetensors`, read (parse it with [`parse_extra`]).
fn read_extra(dir: &Path) -> Result<Vec<u8>> {
    store::read(&dir.join("extra.safetensors"))
}

fn parse_extra<'a>(dir: &Path, bytes: &'a [u8]) -> Result<rl::weights::Loaded<'a>> {
    rl::weights::Loaded::parse(bytes).map_err(corrupt(&dir.join("extra.safetensors")))
}

/// A distiller alone in a state folder (the graph's distiller node).
pub fn save_distiller_state(d: &Distiller, dir: &Path) -> Result<()> {
    let mut extra = TensorFile::default();
    save_distiller(d, dir, &mut extra)?;
    write_extra(extra, dir)
}

/// Restores [`save_distiller_state`]'s folder, after `completed` tasks.
pub fn load_distiller_state(d: &mut Distiller, dir: &Path, completed: usize) -> Result<()> {
    let bytes = read_extra(dir)?;
    load_distiller(d, dir, &parse_extra(dir, &bytes)?, completed)
}

/// Writes the method's whole state into `dir` (a [`partial`] folder).
pub fn save_method(m: &MethodState, dir: &Path) -> Result<()> {
    if let Some(l) = m.learner.as_ref() {
        let (bytes, json) = l.agent_ref().save_state()?;
        store::write_atomic(&dir.join("learner.safetensors"), &bytes)?;
        store::write_atomic(&dir.join("learner.json"), serde_json::to_string(&json)?.as_bytes())?;
    }
    let mut extra = TensorFile::default();
    if let Some(d) = &m.distiller {
        save_distiller(d, dir, &mut extra)?;
    }
    if let Some(kb) = &m.kb {
        store::write_atomic(&dir.join("kb.safetensors"), &kb.kb.to_safetensors()?)?;
        if let Some(e) = &kb.ewc {
            extra.add("kb_ewc.fisher", vec![e.fisher.len()], &e.fisher);
            extra.add("kb_ewc.anchor", vec![e.anchor.len()], &e.anchor);
        }
        let (vectors, counters) = kb.checkpoint_state()?;
        for (name, v) in vectors {
            extra.add(name, vec![v.len()], &v);
        }
        extra.meta.extend(counters.into_iter().map(|(name, c)| (name, c.to_string())));
    }
    if let Some(b) = &m.bc {
        store::add_buffer(&mut extra, "bc", b);
    }
    if let Some((e, k)) = &m.ewc {
        extra.add("ewc.fisher", vec![e.fisher.len()], &e.fisher);
        extra.add("ewc.anchor", vec![e.anchor.len()], &e.anchor);
        extra.meta.insert("ewc.tasks".into(), k.to_string());
    }
    write_extra(extra, dir)
}

/// Restores [`save_method`]'s folder into a fresh `m`, after `completed`
/// tasks; `mid_task`: the task it was saved in the middle of, if any (R&D's
/// online learner lives only inside a task).
pub fn load_method(m: &mut MethodState, dir: &Path, completed: usize, mid_task: Option<usize>) -> Result<()> {
    let cfg = m.cfg.clone();
    if cfg.method != Method::Finetune {
        // (Fine-tuning keeps nothing but the learner; older checkpoints hold an empty, unparsable file.)
        let bytes = read_extra(dir)?;
        let extra = parse_extra(dir, &bytes)?;
        if let Some(d) = m.distiller.as_mut() {
            load_distiller(d, dir, &extra, completed)?;
        }
        if let Some(kb) = m.kb.as_mut() {
            let path = dir.join("kb.safetensors");
            kb.kb.load_safetensors(&store::read(&path)?).map_err(corrupt(&path))?;
            if completed > 0 {
                kb.ewc = Some(Ewc {
                    fisher: store::vector(&extra, "kb_ewc.fisher")?,
                    anchor: store::vector(&extra, "kb_ewc.anchor")?,
                    coefficient: cfg.pandc.ewc_coefficient,
                });
            }
            kb.restore_state(|n| store::vector(&extra, n).ok(), |n| extra.meta(n).ok().and_then(|s| s.parse().ok()))?;
        }
        if m.bc.is_some() {
            m.bc = Some(store::load_buffer(&extra, "bc")?);
        }
        if cfg.method == Method::Ewc && completed > 0 {
            let k: usize = extra.meta("ewc.tasks")?.parse().map_err(|_| Error::State("ewc.tasks".into()))?;
            m.ewc = Some((
                Ewc {
                    fisher: store::vector(&extra, "ewc.fisher")?,
                    anchor: store::vector(&extra, "ewc.anchor")?,
                    coefficient: cfg.ewc.coefficient,
                },
                k,
            ));
        }
    }
    if dir.join("learner.safetensors").exists() && (cfg.method != Method::Rnd || mid_task.is_some()) {
        let mut l = m.fresh_learner(mid_task.unwrap_or(completed))?;
        let (jp, wp) = (dir.join("learner.json"), dir.join("learner.safetensors"));
        let json: serde_json::Value = serde_json::from_slice(&store::read(&jp)?).map_err(corrupt(&jp))?;
        l.agent().load_state(&store::read(&wp)?, &json).map_err(corrupt(&wp))?;
        m.learner = Some(l);
    }
    Ok(())
}
