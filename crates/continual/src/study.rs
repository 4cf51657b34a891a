//! The two-task study (the paper's Figure 2): for pairs (first, second) of
//! tasks from the 8 groups, fine-tune on `second` after learning `first`
//! and compare with learning `second` from scratch. The matrix entry is the
//! success on `second` after fine-tuning from `first`; the from-scratch
//! success is the reference row. Each pair is one sequence run (resumable).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::config::{Method, SequenceConfig};
use crate::error::{Error, Result};
use crate::runner::{run_sequence, RunOptions};
use crate::store;
use crate::tasks::TaskSet;

/// One task per group by default (the group's first task SAC learns).
pub const DEFAULT_TASKS: [&str; 8] =
    ["button-press-topdown", "door-open", "faucet-open", "handle-press", "plate-slide", "push", "sweep", "window-open"];

/// Study configuration.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StudyConfig {
    /// The tasks (rows and columns of the matrix).
    pub tasks: Vec<String>,
    /// Template for each run (method, tasks and name are overwritten).
    pub base: SequenceConfig,
}

/// The study's results.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct StudyResult {
    /// Task names.
    pub tasks: Vec<String>,
    /// `finetuned[a][b]`: success on b after fine-tuning from a (NaN on the diagonal).
    pub finetuned: Vec<Vec<f64>>,
    /// `scratch[b]`: success on b learned from scratch.
    pub scratch: Vec<f64>,
    /// `finetuned[a][b] - scratch[b]`: negative values are negative transfer.
    pub transfer: Vec<Vec<f64>>,
}

/// Runs every pair (and the from-scratch references) under `out`.
pub fn run_study(cfg: &StudyConfig, tasks: &dyn TaskSet, out: &std::path::Path, command: &str) -> Result<StudyResult> {
    if cfg.tasks.len() < 2 {
        return Err(Error::Config("study.tasks: need at least two tasks".into()));
    }
    for (i, t) in cfg.tasks.iter().enumerate() {
        tasks.check(t).map_err(|e| Error::Config(format!("study.tasks[{i}]: {e}")))?;
    }
    let n = cfg.tasks.len();
    let mut scratch = vec![f64::NAN; n];
    for (b, t) in cfg.tasks.iter().enumerate() {
        let mut c = cfg.base.clone();
        c.name = format!("scratch-{t}");
        c.tasks = vec![t.clone()];
        c.method = Method::Finetune;
        let dir = out.join(&c.name);
        let r = run_sequence(&c, tasks, &RunOptions { command: command.into(), ..RunOptions::new(dir) })?;
        scratch[b] = r.r[0][0];
    }
    let mut finetuned = vec![vec![f64::NAN; n]; n];
    for (a, ta) in cfg.tasks.iter().enumerate() {
        for (b, tb) in cfg.tasks.iter().enumerate() {
            if a == b {
                continue;
            }
            let mut c = cfg.base.clone();
            c.name = format!("{ta}--{tb}");
            c.tasks = vec![ta.clone(), tb.clone()];
            c.method = Method::Finetune;
            let dir: PathBuf = out.join(&c.name);
            let r = run_sequence(&c, tasks, &RunOptions { command: command.into(), ..RunOptions::new(dir) })?;
            finetuned[a][b] = r.r[1][1];
        }
    }
    let transfer = finetuned.iter().map(|row| row.iter().zip(&scratch).map(|(f, s)| f - s).collect()).collect();
    let res = StudyResult { tasks: cfg.tasks.clone(), finetuned, scratch, transfer };
    store::write_atomic(&out.join("study.json"), serde_json::to_string_pretty(&res)?.as_bytes())?;
    let rows: Vec<String> = cfg.tasks.iter().map(|t| format!("from {t}")).collect();
    report::heatmap(
        &out.join("two_task_matrix.png"),
        "success on the second task after fine-tuning from the first",
        &rows,
        &cfg.tasks,
        &res.finetuned,
    )?;
    Ok(res)
}
