//! A run's results directory: the success matrix, its references, the
//! metrics and plots, written from the run's state ([`RunnerState`], kept here with what it is written to) by
//! the in-process runner and by the graph's coordinator node alike.
//!
//! - `R.json`, `R.csv` (the success matrix, references, online successes)
//! - `summary.json`, `summary.md` (the Table-1 row), `success_curves.png`, `R.png`
//! - [`POLICY_FILE`]: the deployable policy after the last finished task
//!   (offline actor, multi-head learner or P&C's knowledge base; safetensors,
//!   loadable with `rl::policy_from_safetensors` and served by the policy node)

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::config::{Method, SequenceConfig};
use crate::error::Result;
use crate::metrics::{summarize, Summary};
use crate::store;
use rl::RngState;

/// Everything the runner keeps between tasks.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct RunnerState {
    /// Tasks finished.
    pub completed: usize,
    /// Env steps since the start of the sequence.
    pub global_step: u64,
    /// Rows of R filled so far.
    pub rows: Vec<Vec<f64>>,
    /// The online learner's own success at the end of each task.
    pub online_final: Vec<f64>,
    /// The online learner's success curve during each task (for FT).
    pub online_curves: Vec<Vec<f64>>,
    /// Every evaluation.
    pub evals: Vec<EvalPoint>,
    /// Per-task method diagnostics (distillation, compression, exploration).
    pub task_reports: Vec<serde_json::Value>,
    /// Runner RNG.
    pub rng: Option<RngState>,
    /// Lengths of metrics.jsonl / eval.jsonl at the checkpoint.
    pub log_bytes: (u64, u64),
    /// Wall-clock seconds spent, over all invocations.
    pub elapsed_secs: f64,
    /// Where a task stood at its last mid-task checkpoint (taken at each
    /// evaluation, an episode boundary); `None` between tasks.
    #[serde(default)]
    pub in_task: Option<InTask>,
}

/// A task's loop state at a mid-task checkpoint.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct InTask {
    /// Task index.
    pub index: usize,
    /// The learner's env-step counter when the task started.
    pub task_start: u64,
    /// `global_step` when the task started.
    pub global_start: u64,
    /// The online learner's evaluations so far in this task.
    pub curve: Vec<f64>,
    /// Task step of the next evaluation.
    pub next_eval: u64,
    /// Success of the last (up to 20) training episodes.
    pub recent: Vec<bool>,
    /// The task report so far (ClonEx exploration).
    pub report: serde_json::Map<String, serde_json::Value>,
}

/// The deployable policy's file in a results directory (the same name `rl::train` writes).
pub use rl::POLICY_FILE;

/// One evaluation during the run.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct EvalPoint {
    /// Env steps since the start of the sequence.
    pub global_step: u64,
    /// Task being trained.
    pub task_index: usize,
    /// Env steps into that task.
    pub task_step: u64,
    /// Success of the deployable policy on every task of the sequence.
    pub success: Vec<f64>,
    /// Success of the online learner on the task being trained.
    pub online: f64,
}

/// What a finished (or stopped) run reports.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunReport {
    /// Task names.
    pub tasks: Vec<String>,
    /// The success matrix rows filled.
    pub r: Vec<Vec<f64>>,
    /// Single-task references used.
    pub single: Vec<Option<f64>>,
    /// The online learner's own success at the end of each task.
    pub online_final: Vec<f64>,
    /// Metrics.
    pub summary: Summary,
    /// Tasks finished.
    pub completed: usize,
    /// True when every task is done.
    pub finished: bool,
}

/// Reference successes and curves: another run's online learners, or this
/// run's own when they trained from scratch (R&D).
pub fn references(
    cfg: &SequenceConfig,
    reference: Option<&Path>,
    s: &RunnerState,
) -> Result<(Vec<Option<f64>>, Vec<Option<Vec<f64>>>)> {
    let n = cfg.tasks.len();
    if let Some(dir) = reference {
        let p = dir.join("R.json");
        let v: serde_json::Value = serde_json::from_slice(&store::read(&p)?)?;
        let names: Vec<String> = serde_json::from_value(v["tasks"].clone())?;
        let finals: Vec<f64> = serde_json::from_value(v["online_final"].clone())?;
        let curves: Vec<Vec<f64>> = serde_json::from_value(v["online_curves"].clone())?;
        let find = |t: &str| names.iter().position(|x| x == t);
        return Ok((
            cfg.tasks.iter().map(|t| find(t).and_then(|k| finals.get(k).copied())).collect(),
            cfg.tasks.iter().map(|t| find(t).and_then(|k| curves.get(k).cloned())).collect(),
        ));
    }
    if cfg.method == Method::Rnd {
        return Ok((
            (0..n).map(|k| s.online_final.get(k).copied()).collect(),
            (0..n).map(|k| s.online_curves.get(k).cloned()).collect(),
        ));
    }
    Ok((vec![None; n], vec![None; n]))
}

pub fn write_results(
    cfg: &SequenceConfig,
    out: &Path,
    reference: Option<&Path>,
    s: &RunnerState,
    extra_secs: f64,
) -> Result<RunReport> {
    let out = out.to_path_buf();
    let (single, ref_curves) = references(cfg, reference, s)?;
    let summary = summarize(&s.rows, &single, &s.online_curves, &ref_curves);
    let report = RunReport {
        tasks: cfg.tasks.clone(),
        r: s.rows.clone(),
        single: single.clone(),
        online_final: s.online_final.clone(),
        summary: summary.clone(),
        completed: s.completed,
        finished: s.completed == cfg.tasks.len(),
    };
    let rjson = serde_json::json!({
        "tasks": cfg.tasks,
        "R": s.rows,
        "R_single": single,
        "online_final": s.online_final,
        "online_curves": s.online_curves,
        "task_reports": s.task_reports,
        "completed": s.completed,
    });
    store::write_atomic(&out.join("R.json"), serde_json::to_string_pretty(&rjson)?.as_bytes())?;
    let mut csv = format!("after\\task,{}\n", cfg.tasks.join(","));
    for (i, row) in s.rows.iter().enumerate() {
        let cells: Vec<String> = row.iter().map(|v| format!("{v:.3}")).collect();
        csv.push_str(&format!("{},{}\n", cfg.tasks[i], cells.join(",")));
    }
    store::write_atomic(&out.join("R.csv"), csv.as_bytes())?;
    let sj = serde_json::json!({
        "name": cfg.name,
        "method": cfg.method.name(),
        "algo": cfg.algo,
        "network": cfg.network,
        "tasks": cfg.tasks,
        "steps_per_task": cfg.steps_per_task,
        "seed": cfg.seed,
        "completed": s.completed,
        "elapsed_secs": s.elapsed_secs + extra_secs,
        "summary": summary,
    });
    store::write_atomic(&out.join("summary.json"), serde_json::to_string_pretty(&sj)?.as_bytes())?;
    store::write_atomic(&out.join("summary.md"), table_row(cfg, &summary, s.completed).as_bytes())?;
    if !s.evals.is_empty() {
        let series: Vec<report::Series> = cfg
            .tasks
            .iter()
            .enumerate()
            .map(|(j, t)| report::Series {
                name: t.clone(),
                points: s.evals.iter().map(|p| (p.global_step as f64, p.success[j])).collect(),
            })
            .collect();
        report::line_chart(
            &out.join("success_curves.png"),
            &format!("{}: {} / {}, deployable policy", cfg.name, cfg.method.name(), cfg.algo.name()),
            "env steps through the sequence",
            "success rate",
            &series,
            Some((-0.02, 1.02)),
        )?;
    }
    if !s.rows.is_empty() {
        let n = cfg.tasks.len();
        let mut vals = s.rows.clone();
        vals.resize(n, vec![f64::NAN; n]);
        let rows: Vec<String> = cfg.tasks.iter().map(|t| format!("after {t}")).collect();
        report::heatmap(
            &out.join("R.png"),
            &format!("R: {} / {}", cfg.method.name(), cfg.algo.name()),
            &rows,
            &cfg.tasks,
            &vals,
        )?;
    }
    Ok(report)
}

fn fmt(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.3}")).unwrap_or_else(|| "-".into())
}

/// A Markdown Table-1 row (average success, NT, forgetting, FT).
pub fn table_row(cfg: &SequenceConfig, s: &Summary, completed: usize) -> String {
    let net = if cfg.network.is_empty() {
        String::new()
    } else {
        format!(" + {}", cfg.network.iter().map(|n| format!("{n:?}")).collect::<Vec<_>>().join("+"))
    };
    format!(
        "| method | algo | tasks done | avg success | NT | forgetting | FT |\n|---|---|---|---|---|---|---|\n| {}{} | {:?} | {}/{} | {} | {} | {} | {} |\n",
        cfg.method.name(),
        net,
        cfg.algo,
        completed,
        cfg.tasks.len(),
        fmt(s.average_success),
        fmt(s.negative_transfer),
        fmt(s.forgetting),
        fmt(s.forward_transfer),
    )
}
