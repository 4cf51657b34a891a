//! Experiments: a spec expanded into independent runs (sequence x method x
//! algo x seed, or the two-task study's pairs), their state on disk, and the
//! aggregation of finished runs over seeds into small result files.
//!
//! Each run is an ordinary sequence run ([`crate::run_sequence`]) in its own
//! directory `<runs_dir>/<id>`, so it resumes from its own checkpoint after
//! any interruption; the process pool that runs them in parallel is the
//! `crl experiment` command's. A run holds an exclusive lock on
//! `<dir>/run.lock` while it runs (released by the kernel when the process
//! dies), which is how a status query tells running from stopped and how
//! two invocations are kept from running the same run.
//!
//! The results directory (committed) is the durable record of every finished
//! run; the runs directory holds checkpoints and may be lost (a new machine).
//! [`Experiment::restore_recorded`] brings a recorded run back as finished
//! when its checkpoint is gone, unless a run still to run starts from its
//! networks (then it runs again, and [`check_reproduction`] compares the new
//! results with the record: the same seed must give the same bits on any
//! machine; `--rerun-recorded` runs everything again for that check).

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::config::SequenceConfig;
use crate::error::{Error, Result};
use crate::metrics::{summarize, Summary};
use crate::results::EvalPoint;
use crate::runner::RunnerState;
use crate::store;
use crate::study::StudySpec;
use crate::tasks::TaskSet;

/// One run of an experiment.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct PlannedRun {
    /// Its directory under the runs directory (`/`-separated, unique).
    pub id: String,
    /// Its fully resolved config (seed included).
    pub config: SequenceConfig,
    /// A run that must finish first (the two-task study's first task).
    pub after: Option<String>,
    /// A run whose from-scratch online learners give this run's R_single
    /// (fine-tuning's negative transfer): an R&D run of the same tasks and seed.
    pub reference: Option<String>,
}

impl PlannedRun {
    /// A run with no dependency and no reference.
    pub fn new(id: String, config: SequenceConfig) -> Self {
        Self { id, config, after: None, reference: None }
    }
}

/// A named sequence config run over the experiment's seeds.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SequenceEntry {
    /// Entry id: runs are `<id>_s<seed>`.
    pub id: String,
    /// The config (its seed is replaced by each of the experiment's seeds).
    pub config: SequenceConfig,
    /// Entry whose run of the same seed is this entry's reference.
    pub reference: Option<String>,
}

/// What an experiment runs.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(rename_all = "snake_case")]
pub enum Design {
    /// Sequence runs: every entry x every seed.
    Sequences {
        /// The entries.
        entries: Vec<SequenceEntry>,
        /// Seeds.
        seeds: Vec<u64>,
    },
    /// The two-task study.
    Study(StudySpec),
}

/// A resolved experiment.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Experiment {
    /// Name (results go to `results_dir`).
    pub name: String,
    /// Where the runs (checkpoints included) live, outside the work tree.
    pub runs_dir: PathBuf,
    /// Where the small aggregated results go (committed).
    pub results_dir: PathBuf,
    /// The design.
    pub design: Design,
}

impl Experiment {
    /// Expands the design into runs (validated against `tasks`).
    pub fn plan(&self, tasks: &dyn TaskSet) -> Result<Vec<PlannedRun>> {
        let runs = match &self.design {
            Design::Sequences { entries, seeds } => {
                if entries.is_empty() || seeds.is_empty() {
                    return Err(Error::Config("experiment: needs at least one sequence and one seed".into()));
                }
                let mut runs = Vec::new();
                for e in entries {
                    if let Some(r) = &e.reference {
                        if !entries.iter().any(|x| &x.id == r) {
                            return Err(Error::Config(format!("sequences.{}.reference: no entry {r:?}", e.id)));
                        }
                    }
                }
                // Seed by seed, so the first seeds complete every entry first.
                for &seed in seeds {
                    for e in entries {
                        let mut c = e.config.clone();
                        c.seed = seed;
                        c.validate(tasks).map_err(|err| Error::Config(format!("sequences.{}: {err}", e.id)))?;
                        let mut r = PlannedRun::new(seq_run_id(&e.id, seed), c);
                        r.reference = e.reference.as_ref().map(|x| seq_run_id(x, seed));
                        runs.push(r);
                    }
                }
                runs
            }
            Design::Study(s) => s.plan(&self.runs_dir, tasks)?,
        };
        let mut ids: Vec<&str> = runs.iter().map(|r| r.id.as_str()).collect();
        ids.sort_unstable();
        if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
            return Err(Error::Config(format!("experiment: two runs share the id {:?}", w[0])));
        }
        Ok(runs)
    }

    /// The directory of run `id`.
    pub fn run_dir(&self, id: &str) -> PathBuf {
        self.runs_dir.join(id)
    }

    /// Where the results directory keeps run `id`'s small files.
    pub fn recorded_dir(&self, id: &str) -> PathBuf {
        self.results_dir.join("runs").join(id)
    }

    /// Brings back as finished, from the results directory, every run whose
    /// run directory has no state (its checkpoints are gone: another machine,
    /// a cleaned cache) and that the record holds finished with exactly the
    /// planned config. A run another run starts from (a study's first task)
    /// is restored only when every run starting from it is finished here or
    /// restored too: its networks are not recorded, so while one of those
    /// still has to run it runs again (and is compared with its record,
    /// [`check_reproduction`]). Writes `restored.json` in each restored
    /// run's directory and returns their ids.
    pub fn restore_recorded(&self, runs: &[PlannedRun]) -> Result<Vec<String>> {
        // The runs the record could bring back, before asking who needs whom.
        let mut back = BTreeSet::new();
        for r in runs {
            let dir = self.run_dir(&r.id);
            let rec = self.recorded_dir(&r.id);
            if !(dir.join(STATE).exists()
                || dir.join(RESTORED).exists()
                || final_success(&rec)?.is_none()
                || is_locked(&dir)?
                || !same_config(&rec, &r.config)?)
            {
                back.insert(r.id.clone());
            }
        }
        // Drop the first tasks that a run still to run starts from, until
        // none is left (a run dropped may itself be another's first task).
        let mut finished_here = BTreeSet::new();
        for r in runs {
            if final_success(&self.run_dir(&r.id))?.is_some() {
                finished_here.insert(r.id.clone());
            }
        }
        loop {
            let needed: Vec<String> = back
                .iter()
                .filter(|id| {
                    runs.iter().any(|x| {
                        x.after.as_deref() == Some(id.as_str())
                            && !back.contains(&x.id)
                            && !finished_here.contains(&x.id)
                    })
                })
                .cloned()
                .collect();
            if needed.is_empty() {
                break;
            }
            for id in needed {
                back.remove(&id);
            }
        }
        let mut out = Vec::new();
        for r in runs.iter().filter(|r| back.contains(&r.id)) {
            let dir = self.run_dir(&r.id);
            let rec = self.recorded_dir(&r.id);
            std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
            for f in RECORD_FILES {
                let src = rec.join(f);
                if src.exists() {
                    std::fs::copy(&src, dir.join(f)).map_err(|e| Error::io(&src, e))?;
                }
            }
            let note = serde_json::json!({
                "restored_from": rec,
                "why": "finished in the results directory, no checkpoint in the runs directory; not rerun",
            });
            store::write_atomic(&dir.join(RESTORED), serde_json::to_string_pretty(&note)?.as_bytes())?;
            out.push(r.id.clone());
        }
        Ok(out)
    }

    /// Aggregates what has finished (and, for sequences, what is partly
    /// done) into `results_dir`; returns the aggregate as JSON.
    pub fn aggregate(&self, tasks: &dyn TaskSet) -> Result<serde_json::Value> {
        let out = &self.results_dir;
        std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
        let runs = self.plan(tasks)?;
        let status: Vec<RunProgress> = runs.iter().map(|r| progress(r, &self.run_dir(&r.id))).collect::<Result<_>>()?;
        store::write_atomic(&out.join("status.json"), serde_json::to_string_pretty(&status)?.as_bytes())?;
        match &self.design {
            Design::Study(s) => {
                // A run finished here, else its record in the results directory
                // (a first task not rerun yet on this machine), else nothing.
                let mut dirs = BTreeMap::new();
                for r in &runs {
                    let (here, rec) = (self.run_dir(&r.id), self.recorded_dir(&r.id));
                    let recorded = final_success(&here)?.is_none()
                        && final_success(&rec)?.is_some()
                        && same_config(&rec, &r.config)?;
                    dirs.insert(r.id.clone(), if recorded { rec } else { here });
                }
                let dir_of = |id: &str| dirs.get(id).cloned().unwrap_or_else(|| self.run_dir(id));
                Ok(serde_json::to_value(crate::study::aggregate(s, &dir_of, out)?)?)
            }
            Design::Sequences { entries, seeds } => {
                let mut all = serde_json::Map::new();
                for e in entries {
                    let a = aggregate_entry(self, e, seeds)?;
                    all.insert(e.id.clone(), serde_json::to_value(&a)?);
                }
                plot_online_overlay(self, entries, seeds)?;
                plot_tasks(self, entries, seeds)?;
                let v = serde_json::Value::Object(all);
                store::write_atomic(&out.join("aggregate.json"), serde_json::to_string_pretty(&v)?.as_bytes())?;
                store::write_atomic(&out.join("summary.md"), sequences_md(self, entries, seeds, &v).as_bytes())?;
                Ok(v)
            }
        }
    }
}

/// Run id of a sequence entry's seed.
pub fn seq_run_id(entry: &str, seed: u64) -> String {
    format!("{entry}_s{seed}")
}

/// Mean, spread and a 95% interval of a few numbers.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Stats {
    /// How many.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Smallest.
    pub min: f64,
    /// Largest.
    pub max: f64,
    /// Sample standard deviation (0 for one value).
    pub std: f64,
    /// Half width of the 95% Student-t interval of the mean (`None` for one value).
    pub ci95: Option<f64>,
}

/// Two-sided 97.5% quantiles of Student's t for 1..=30 degrees of freedom.
const T975: [f64; 30] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131, 2.120,
    2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
];

impl Stats {
    /// Statistics of `v`; `None` when empty. NaNs are not expected (success rates).
    pub fn of(v: &[f64]) -> Option<Self> {
        if v.is_empty() {
            return None;
        }
        let n = v.len();
        let mean = v.iter().sum::<f64>() / n as f64;
        let min = v.iter().copied().fold(f64::INFINITY, f64::min);
        let max = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let std = if n > 1 { (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt() } else { 0.0 };
        let ci95 = (n > 1).then(|| T975.get(n - 2).copied().unwrap_or(1.96) * std / (n as f64).sqrt());
        Some(Self { n, mean, min, max, std, ci95 })
    }
}

/// Where a run stands on disk.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RunProgress {
    /// Run id.
    pub id: String,
    /// Tasks in its sequence.
    pub tasks: usize,
    /// Tasks finished.
    pub completed: usize,
    /// Env steps done (at the last checkpoint).
    pub global_step: u64,
    /// Env steps of the whole run.
    pub total_steps: u64,
    /// Wall-clock seconds spent so far (at the last checkpoint).
    pub elapsed_secs: f64,
    /// Every task done.
    pub finished: bool,
    /// A process holds its lock now.
    pub running: bool,
    /// Finished on another machine: brought back from the results directory
    /// ([`Experiment::restore_recorded`]), with no checkpoint here.
    #[serde(default)]
    pub restored: bool,
}

impl RunProgress {
    /// "done", "restored" (done elsewhere, recorded), "running", "partial" or "pending".
    pub fn state(&self) -> &'static str {
        match (self.finished, self.running, self.global_step > 0) {
            (true, _, _) if self.restored => "restored",
            (true, _, _) => "done",
            (false, true, _) => "running",
            (false, false, true) => "partial",
            _ => "pending",
        }
    }
}

/// A run's checkpointed state, relative to its directory.
pub const STATE: &str = "checkpoint/runner.json";
/// Marks a run brought back from the results directory.
pub const RESTORED: &str = "restored.json";
/// A rerun's comparison with its record.
pub const REPRODUCED: &str = "reproduced.json";
/// The learner's updates of a run, thinned from its `metrics.jsonl` for the record ([`write_updates`]).
pub const UPDATES: &str = "updates.jsonl";
/// The small files of a run that the results directory keeps (never checkpoints).
pub const RECORD_FILES: [&str; 8] =
    ["R.json", "summary.json", "eval.jsonl", "config.json", "run.json", "provenance.json", REPRODUCED, UPDATES];
/// The most lines [`write_updates`] keeps.
pub const MAX_UPDATE_LINES: usize = 400;

/// Writes `dir/updates.jsonl` from `dir/metrics.jsonl`: its lines that report
/// an update of the learner (a `losses/` key: PPO's entropy, log-std,
/// approx-KL and value loss per iteration, SAC's Q values and alpha per
/// round), at most [`MAX_UPDATE_LINES`] evenly spaced ones, the first and the
/// last always kept, so what the learner did survives in the record after the
/// metrics (hundreds of kB per run, with every episode) are gone with the
/// machine. Returns the lines written; writes nothing without `metrics.jsonl`.
pub fn write_updates(dir: &Path) -> Result<usize> {
    let src = dir.join("metrics.jsonl");
    if !src.exists() {
        return Ok(0);
    }
    let text = String::from_utf8_lossy(&store::read(&src)?).into_owned();
    let lines: Vec<&str> = text.lines().filter(|l| l.contains("\"losses/")).collect();
    let kept = thin(&lines, MAX_UPDATE_LINES);
    let out: String = kept.iter().flat_map(|l| [*l, "\n"]).collect();
    store::write_atomic(&dir.join(UPDATES), out.as_bytes())?;
    Ok(kept.len())
}

/// At most `max` (>= 2) items of `xs`, evenly spaced, the first and the last kept.
pub fn thin<T: Copy>(xs: &[T], max: usize) -> Vec<T> {
    let max = max.max(2);
    if xs.len() <= max {
        return xs.to_vec();
    }
    (0..max).map(|i| xs[i * (xs.len() - 1) / (max - 1)]).collect()
}

/// Whether the config recorded in `dir` is `planned`, up to the directory a
/// pair starts from (an absolute path under the runs directory, which differs
/// between machines; the run it names is fixed by the plan).
fn same_config(dir: &Path, planned: &SequenceConfig) -> Result<bool> {
    let p = dir.join("config.json");
    if !p.exists() {
        return Ok(false);
    }
    let mut stored: serde_json::Value = read_json(&p)?;
    let mut want = serde_json::to_value(planned)?;
    for v in [&mut stored, &mut want] {
        if let Some(o) = v.as_object_mut() {
            let from = o.get("init_from").map(|f| !f.is_null()).unwrap_or(false);
            o.insert("init_from".into(), serde_json::Value::Bool(from));
        }
    }
    Ok(stored == want)
}

/// What a rerun of a recorded run must give again: R, the online curves and
/// every evaluation (wall-clock fields left out).
fn outcome(dir: &Path) -> Result<serde_json::Value> {
    let r = read_json(&dir.join("R.json"))?;
    let evals: Vec<serde_json::Value> = String::from_utf8_lossy(&store::read(&dir.join("eval.jsonl"))?)
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(serde_json::from_str)
        .collect::<std::result::Result<_, _>>()?;
    Ok(serde_json::json!({
        "R": r["R"], "online_curves": r["online_curves"], "online_final": r["online_final"], "evals": evals,
    }))
}

/// After a finished rerun of a run the results directory already holds
/// finished (`recorded`), compares the two and writes `reproduced.json` in
/// `dir`: `identical`, and both outcomes where they differ. `None` when
/// there is no finished record to compare with.
pub fn check_reproduction(dir: &Path, recorded: &Path) -> Result<Option<bool>> {
    if final_success(recorded)?.is_none() || final_success(dir)?.is_none() {
        return Ok(None);
    }
    let (now, then) = (outcome(dir)?, outcome(recorded)?);
    let identical = now == then;
    let machine = |d: &Path| -> serde_json::Value {
        read_json(&d.join("provenance.json")).ok().and_then(|p| p.as_array()?.last().cloned()).unwrap_or_default()
    };
    let mut v = serde_json::json!({
        "identical": identical,
        "compared": "R, online_curves, online_final and every line of eval.jsonl",
        "recorded_run": machine(recorded),
        "this_run": machine(dir),
    });
    if !identical {
        v["recorded"] = then;
        v["now"] = now;
    }
    store::write_atomic(&dir.join(REPRODUCED), serde_json::to_string_pretty(&v)?.as_bytes())?;
    Ok(Some(identical))
}

/// The state of `run` in `dir`.
pub fn progress(run: &PlannedRun, dir: &Path) -> Result<RunProgress> {
    let n = run.config.tasks.len();
    let mut p = RunProgress {
        id: run.id.clone(),
        tasks: n,
        completed: 0,
        global_step: 0,
        total_steps: run.config.total_steps(),
        elapsed_secs: 0.0,
        finished: false,
        running: is_locked(dir)?,
        restored: false,
    };
    let state = dir.join(STATE);
    if state.exists() {
        let s: RunnerState = serde_json::from_slice(&store::read(&state)?)?;
        p.completed = s.completed;
        p.global_step = s.global_step;
        p.elapsed_secs = s.elapsed_secs;
        p.finished = s.completed >= n;
    } else if dir.join(RESTORED).exists() && final_success(dir)?.is_some() {
        p.completed = n;
        p.global_step = p.total_steps;
        p.elapsed_secs = read_json(&dir.join("summary.json"))?["elapsed_secs"].as_f64().unwrap_or(0.0);
        p.finished = true;
        p.restored = true;
    }
    Ok(p)
}

/// The final success of a finished one-task run (`R[0][0]`), `None` when it
/// has not finished.
pub fn final_success(dir: &Path) -> Result<Option<f64>> {
    let p = dir.join("R.json");
    if !p.exists() {
        return Ok(None);
    }
    let v: serde_json::Value = serde_json::from_slice(&store::read(&p)?)?;
    let n = v["tasks"].as_array().map_or(0, |t| t.len());
    if n == 0 || v["completed"].as_u64() != Some(n as u64) {
        return Ok(None);
    }
    Ok(v["R"][n - 1][n - 1].as_f64())
}

const LOCK: &str = "run.lock";

/// Takes the run's lock (creating its directory); `None` when another
/// process holds it. The lock lasts as long as the returned file is open.
pub fn lock(dir: &Path) -> Result<Option<File>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let p = dir.join(LOCK);
    let f =
        std::fs::OpenOptions::new().create(true).truncate(false).write(true).open(&p).map_err(|e| Error::io(&p, e))?;
    match f.try_lock() {
        Ok(()) => {
            use std::io::Write;
            let mut g = &f;
            let _ = g.write_all(format!("{}\n", std::process::id()).as_bytes());
            Ok(Some(f))
        }
        Err(std::fs::TryLockError::WouldBlock) => Ok(None),
        Err(std::fs::TryLockError::Error(e)) => Err(Error::io(&p, e)),
    }
}

/// True when a process holds the run's lock.
pub fn is_locked(dir: &Path) -> Result<bool> {
    let p = dir.join(LOCK);
    if !p.exists() {
        return Ok(false);
    }
    let f = File::open(&p).map_err(|e| Error::io(&p, e))?;
    match f.try_lock_shared() {
        Ok(()) => Ok(false),
        Err(std::fs::TryLockError::WouldBlock) => Ok(true),
        Err(std::fs::TryLockError::Error(e)) => Err(Error::io(&p, e)),
    }
}

/// One seed's run of an entry, as read back.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SeedResult {
    /// Seed.
    pub seed: u64,
    /// Tasks finished.
    pub completed: usize,
    /// The rows of R filled.
    pub r: Vec<Vec<f64>>,
    /// The online learner's success at the end of each finished task.
    pub online_final: Vec<f64>,
    /// Its metrics (negative transfer against the entry's reference).
    pub summary: Summary,
}

/// An entry over its seeds.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct EntryAggregate {
    /// Task names.
    pub tasks: Vec<String>,
    /// Method and algorithm.
    pub method: String,
    /// Algorithm.
    pub algo: String,
    /// Env steps per task.
    pub steps_per_task: u64,
    /// Every seed with at least one finished task.
    pub seeds: Vec<SeedResult>,
    /// Seeds with every task finished.
    pub finished_seeds: Vec<u64>,
    /// Mean R over the finished seeds (cell by cell), with its stats.
    pub r_stats: Vec<Vec<Option<Stats>>>,
    /// Average success, negative transfer, forgetting, forward transfer over
    /// the finished seeds.
    pub metrics: BTreeMap<String, Option<Stats>>,
}

fn read_json(p: &Path) -> Result<serde_json::Value> {
    Ok(serde_json::from_slice(&store::read(p)?)?)
}

/// A run's `eval.jsonl`, read once.
#[derive(Debug, Default)]
pub struct RunEvals {
    /// The evaluations during its tasks (rows of R left out).
    pub evals: Vec<EvalPoint>,
    /// The deployable policy's success on every task through the run, as
    /// (global step, success per task): every evaluation, except that a task's
    /// end (the `"row"` line, written after the task's method step: R&D's
    /// distillation, P&C's compression) replaces the in-task evaluation at the
    /// same env step, so a curve ends where its R row does.
    pub deployable: Vec<(u64, Vec<f64>)>,
}

/// Reads a run's `eval.jsonl` (nothing when it has none yet).
pub fn read_run_evals(dir: &Path) -> Result<RunEvals> {
    let p = dir.join("eval.jsonl");
    let mut out = RunEvals::default();
    if !p.exists() {
        return Ok(out);
    }
    let text = String::from_utf8_lossy(&store::read(&p)?).into_owned();
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let v: serde_json::Value = serde_json::from_str(line)?;
        if v.get("task_index").is_some() {
            let e: EvalPoint = serde_json::from_value(v)?;
            out.deployable.push((e.global_step, e.success.clone()));
            out.evals.push(e);
        } else if let (Some(step), Ok(success)) =
            (v["global_step"].as_u64(), serde_json::from_value::<Vec<f64>>(v["success"].clone()))
        {
            match out.deployable.last_mut() {
                Some(last) if last.0 == step => last.1 = success,
                _ => out.deployable.push((step, success)),
            }
        }
    }
    Ok(out)
}

/// The evaluations of a run during its tasks ([`RunEvals::evals`]).
pub fn read_evals(dir: &Path) -> Result<Vec<EvalPoint>> {
    Ok(read_run_evals(dir)?.evals)
}

fn aggregate_entry(x: &Experiment, e: &SequenceEntry, seeds: &[u64]) -> Result<EntryAggregate> {
    let n = e.config.tasks.len();
    let mut res = Vec::new();
    for &seed in seeds {
        let dir = x.run_dir(&seq_run_id(&e.id, seed));
        if !dir.join("R.json").exists() {
            continue;
        }
        let v = read_json(&dir.join("R.json"))?;
        let mut s = RunnerState {
            rows: serde_json::from_value(v["R"].clone())?,
            online_final: serde_json::from_value(v["online_final"].clone())?,
            online_curves: serde_json::from_value(v["online_curves"].clone())?,
            ..Default::default()
        };
        s.completed = s.rows.len();
        if s.completed == 0 {
            continue;
        }
        let reference = e.reference.as_ref().map(|r| x.run_dir(&seq_run_id(r, seed)));
        let reference = reference.filter(|d| d.join("R.json").exists());
        let mut cfg = e.config.clone();
        cfg.seed = seed;
        let (single, ref_curves) = crate::results::references(&cfg, reference.as_deref(), &s)?;
        let summary = summarize(&s.rows, &single, &s.online_curves, &ref_curves);
        res.push(SeedResult { seed, completed: s.completed, r: s.rows, online_final: s.online_final, summary });
    }
    let done: Vec<&SeedResult> = res.iter().filter(|r| r.completed == n).collect();
    let r_stats = (0..n)
        .map(|i| (0..n).map(|j| Stats::of(&done.iter().map(|r| r.r[i][j]).collect::<Vec<_>>())).collect())
        .collect();
    let mut metrics = BTreeMap::new();
    let pick: [(&str, fn(&Summary) -> Option<f64>); 4] = [
        ("average_success", |s| s.average_success),
        ("negative_transfer", |s| s.negative_transfer),
        ("forgetting", |s| s.forgetting),
        ("forward_transfer", |s| s.forward_transfer),
    ];
    for (name, f) in pick {
        let v: Vec<f64> = done.iter().filter_map(|r| f(&r.summary)).collect();
        metrics.insert(name.to_string(), Stats::of(&v));
    }
    let agg = EntryAggregate {
        tasks: e.config.tasks.clone(),
        method: e.config.method.name().into(),
        algo: format!("{:?}", e.config.algo).to_lowercase(),
        steps_per_task: e.config.steps_per_task,
        finished_seeds: done.iter().map(|r| r.seed).collect(),
        seeds: res,
        r_stats,
        metrics,
    };
    plot_entry(x, e, seeds)?;
    Ok(agg)
}

/// (x, mean, min, max) over the seeds that have a value at x.
pub(crate) fn band(points: &[Vec<(f64, f64)>]) -> Vec<(f64, f64, f64, f64)> {
    let mut at: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
    for run in points {
        for &(x, y) in run {
            at.entry(x as u64).or_default().push(y);
        }
    }
    at.into_iter().filter_map(|(x, v)| Stats::of(&v).map(|s| (x as f64, s.mean, s.min, s.max))).collect()
}

fn seed_evals(x: &Experiment, entry: &str, seeds: &[u64]) -> Result<Vec<RunEvals>> {
    seeds.iter().map(|&s| read_run_evals(&x.run_dir(&seq_run_id(entry, s)))).collect()
}

/// Per seed, task `j`'s deployable curve ([`RunEvals::deployable`]).
fn task_curves(runs: &[RunEvals], j: usize) -> Vec<Vec<(f64, f64)>> {
    runs.iter().map(|r| r.deployable.iter().filter_map(|(g, s)| s.get(j).map(|y| (*g as f64, *y))).collect()).collect()
}

/// `<id>_deployable.png` (and `.svg`, as every figure): the deployable policy's success on every task over
/// the sequence; `<id>_online.png`: the online learner on the task it trains
/// (for R&D: each task learned from scratch); with min-max bands over seeds.
/// `curves.csv` rows go to `<id>_curves.csv`.
fn plot_entry(x: &Experiment, e: &SequenceEntry, seeds: &[u64]) -> Result<()> {
    let evals = seed_evals(x, &e.id, seeds)?;
    if evals.iter().all(|r| r.evals.is_empty()) {
        return Ok(());
    }
    let mut csv = String::from("curve,task,global_step,mean,min,max\n");
    let mut series = Vec::new();
    for (j, t) in e.config.tasks.iter().enumerate() {
        let b = band(&task_curves(&evals, j));
        for (gx, m, lo, hi) in &b {
            csv.push_str(&format!("deployable,{t},{gx},{m},{lo},{hi}\n"));
        }
        series.push(report::BandSeries { name: t.clone(), points: b });
    }
    let title = format!(
        "{}: {} / {}, deployable policy, {}",
        x.name,
        e.id,
        e.config.algo.name(),
        over_seeds(&[with_curves(&evals)], seeds.len())
    );
    let png = x.results_dir.join(format!("{}_deployable.png", e.id));
    let marks = task_marks(&e.config);
    success_chart(&png, &title, &series, &marks)?;
    let online = online_band(&evals);
    for (gx, m, lo, hi) in &online {
        csv.push_str(&format!("online,,{gx},{m},{lo},{hi}\n"));
    }
    let title = format!(
        "{}: {}, online learner on the task it trains, {}",
        x.name,
        e.id,
        over_seeds(&[with_curves(&evals)], seeds.len())
    );
    let png = x.results_dir.join(format!("{}_online.png", e.id));
    let s = [report::BandSeries { name: e.id.clone(), points: online }];
    success_chart(&png, &title, &s, &marks)?;
    store::write_atomic(&x.results_dir.join(format!("{}_curves.csv", e.id)), csv.as_bytes())
}

/// What a figure's lines and bands are: "mean, band min-max over 3 seeds",
/// from how many seeds each drawn entry has curves for (runs still going
/// count: their curves so far are drawn) out of the spec's `planned`, so a
/// figure aggregated mid-experiment says "1 seed of 3 so far".
fn over_seeds(with_curves: &[usize], planned: usize) -> String {
    let lo = with_curves.iter().copied().min().unwrap_or(0);
    let hi = with_curves.iter().copied().max().unwrap_or(0);
    let so_far = if lo < planned { format!(" of {planned} so far") } else { String::new() };
    match (lo, hi) {
        (1, 1) => format!("1 seed{so_far}"),
        (lo, hi) if lo == hi => format!("mean, band min-max over {hi} seeds{so_far}"),
        (lo, hi) => format!("mean, band min-max over {lo}-{hi} seeds{so_far}"),
    }
}

/// Seeds with at least one evaluation.
fn with_curves(runs: &[RunEvals]) -> usize {
    runs.iter().filter(|r| !r.evals.is_empty()).count()
}

/// The x axis of every sequence figure.
const SEQUENCE_STEPS: &str = "env steps through the sequence";

/// A success-rate chart over the sequence's env steps, with the tasks' starts marked.
fn success_chart(png: &Path, title: &str, series: &[report::BandSeries], marks: &[(f64, String)]) -> Result<()> {
    Ok(report::band_chart_marked(png, title, SEQUENCE_STEPS, "success rate", series, Some((-0.02, 1.02)), marks)?)
}

/// `tasks.png` (and `.svg`): the paper's layout for a sequence, one panel per
/// task with every entry's deployable policy on that task through the whole
/// sequence (mean line, min-max band over seeds), the tasks' starts marked.
/// Entries on other task lists add their own panels; marks are drawn only
/// when every entry runs the same tasks on the same budgets.
fn plot_tasks(x: &Experiment, entries: &[SequenceEntry], seeds: &[u64]) -> Result<()> {
    let mut panels: Vec<report::Panel> = Vec::new();
    let mut drawn = Vec::new();
    for e in entries {
        let evals = seed_evals(x, &e.id, seeds)?;
        if evals.iter().all(|r| r.evals.is_empty()) {
            continue;
        }
        drawn.push(with_curves(&evals));
        for (j, t) in e.config.tasks.iter().enumerate() {
            let s = report::BandSeries { name: e.id.clone(), points: band(&task_curves(&evals, j)) };
            match panels.iter_mut().find(|p| &p.title == t) {
                Some(p) => p.series.push(s),
                None => panels.push(report::Panel { title: t.clone(), series: vec![s] }),
            }
        }
    }
    if panels.is_empty() {
        return Ok(());
    }
    let marks = match entries.split_first() {
        Some((first, rest)) if rest.iter().all(|e| task_marks(&e.config) == task_marks(&first.config)) => {
            task_marks(&first.config)
        }
        _ => Vec::new(),
    };
    let algos: Vec<&str> =
        entries.iter().map(|e| e.config.algo.name()).collect::<std::collections::BTreeSet<_>>().into_iter().collect();
    let title = format!(
        "{}: the deployable policy's success on each task ({}; {})",
        x.name,
        algos.join(", "),
        over_seeds(&drawn, seeds.len())
    );
    let png = x.results_dir.join("tasks.png");
    Ok(report::panels(&png, &title, SEQUENCE_STEPS, "success rate", &panels, 3, Some((-0.02, 1.02)), &marks)?)
}

/// Where each task of the sequence starts (global env step) and its name.
fn task_marks(c: &crate::config::SequenceConfig) -> Vec<(f64, String)> {
    let mut at = 0u64;
    c.tasks
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let m = (at as f64, t.clone());
            at += c.budget(i);
            m
        })
        .collect()
}

fn online_band(runs: &[RunEvals]) -> Vec<(f64, f64, f64, f64)> {
    let pts: Vec<Vec<(f64, f64)>> =
        runs.iter().map(|r| r.evals.iter().map(|p| (p.global_step as f64, p.online)).collect()).collect();
    band(&pts)
}

/// `online.png`: every entry's online learner over the sequence in one chart
/// (the paper's Figure 1 (c), with R&D's reset learners beside fine-tuning).
fn plot_online_overlay(x: &Experiment, entries: &[SequenceEntry], seeds: &[u64]) -> Result<()> {
    let mut series = Vec::new();
    let mut drawn = Vec::new();
    for e in entries {
        let evals = seed_evals(x, &e.id, seeds)?;
        let b = online_band(&evals);
        if !b.is_empty() {
            drawn.push(with_curves(&evals));
            series.push(report::BandSeries { name: e.id.clone(), points: b });
        }
    }
    if series.is_empty() {
        return Ok(());
    }
    let title = format!("{}: online learner on the task being trained, {}", x.name, over_seeds(&drawn, seeds.len()));
    let marks = entries.first().map(|e| task_marks(&e.config)).unwrap_or_default();
    success_chart(&x.results_dir.join("online.png"), &title, &series, &marks)?;
    Ok(())
}

fn fmt_stats(v: &serde_json::Value) -> String {
    let Ok(Some(s)) = serde_json::from_value::<Option<Stats>>(v.clone()) else { return "-".into() };
    match s.ci95 {
        Some(c) => format!("{:.3} ± {:.3} [{:.3}, {:.3}]", s.mean, c, s.min, s.max),
        None => format!("{:.3}", s.mean),
    }
}

fn sequences_md(x: &Experiment, entries: &[SequenceEntry], seeds: &[u64], v: &serde_json::Value) -> String {
    let mut s = format!(
        "# {}\n\nSeeds {seeds:?}. Each cell: mean ± 95% t-interval half width [min, max] over the seeds \
         whose runs finished; the online learner's references come from the `reference` entry.\n\n\
         | entry | method | algo | steps/task | seeds done | avg success | NT | forgetting | FT |\n\
         |---|---|---|---|---|---|---|---|---|\n",
        x.name
    );
    for e in entries {
        let a = &v[&e.id];
        let m = &a["metrics"];
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            e.id,
            e.config.method.name(),
            e.config.algo.label(),
            (0..e.config.tasks.len()).map(|i| e.config.budget(i).to_string()).collect::<Vec<_>>().join("+"),
            a["finished_seeds"].as_array().map_or(0, |x| x.len()),
            fmt_stats(&m["average_success"]),
            fmt_stats(&m["negative_transfer"]),
            fmt_stats(&m["forgetting"]),
            fmt_stats(&m["forward_transfer"]),
        ));
    }
    s.push_str(
        "\nPer task: the online learner's success when its training on the task ended (mean over \
         the seeds that got past it), and the deployable policy's success on it after the last task \
         (mean over the finished seeds).\n\n\
         | entry | task | online at the end of its training | deployable after the last task |\n|---|---|---|---|\n",
    );
    for e in entries {
        let Ok(a) = serde_json::from_value::<EntryAggregate>(v[&e.id].clone()) else { continue };
        let done: Vec<&SeedResult> = a.seeds.iter().filter(|r| r.completed == a.tasks.len()).collect();
        for (j, t) in a.tasks.iter().enumerate() {
            // A task's own training is over once the seed's run got past it.
            let online: Vec<f64> = a.seeds.iter().filter_map(|r| r.online_final.get(j).copied()).collect();
            let last: Vec<f64> = done.iter().filter_map(|r| r.r.last().and_then(|row| row.get(j)).copied()).collect();
            let f = |v: &[f64]| Stats::of(v).map_or("-".to_string(), |s| format!("{:.2}", s.mean));
            s.push_str(&format!("| {} | {t} | {} | {} |\n", e.id, f(&online), f(&last)));
        }
    }
    s
}

/// Method of a planned run (for listings).
pub fn describe(run: &PlannedRun) -> String {
    // `init_from` is fine-tuning only (validated).
    let reset: Vec<&str> = run.config.init_reset.iter().map(|p| p.name()).collect();
    let m = match (&run.config.init_from, reset.is_empty()) {
        (None, _) => run.config.method.name().to_string(),
        (Some(_), true) => "finetune (from first task)".into(),
        (Some(_), false) => format!("finetune (from first task, {} reset)", reset.join("+")),
    };
    let steps: Vec<String> = (0..run.config.tasks.len()).map(|i| run.config.budget(i).to_string()).collect();
    format!("{} {} {} x {} steps", m, run.config.algo.label(), run.config.tasks.join(">"), steps.join("+"))
}

#[cfg(test)]
mod tests {
    use super::{over_seeds, read_run_evals, thin};

    #[test]
    fn a_tasks_end_replaces_the_evaluation_at_its_step() {
        let dir = tempfile::tempdir().unwrap();
        let lines = [
            r#"{"global_step":5,"online":1.0,"success":[1.0,0.0],"task_index":0,"task_step":5}"#,
            r#"{"global_step":10,"online":1.0,"success":[0.0,0.0],"task_index":0,"task_step":10}"#,
            r#"{"global_step":10,"row":0,"success":[1.0,0.0]}"#,
            r#"{"global_step":15,"online":0.0,"success":[1.0,0.0],"task_index":1,"task_step":5}"#,
            r#"{"global_step":20,"online":1.0,"success":[1.0,0.0],"task_index":1,"task_step":10}"#,
            r#"{"global_step":20,"row":1,"success":[1.0,1.0]}"#,
        ];
        std::fs::write(dir.path().join("eval.jsonl"), lines.join("\n") + "\n").unwrap();
        let r = read_run_evals(dir.path()).unwrap();
        let want = vec![(5, vec![1.0, 0.0]), (10, vec![1.0, 0.0]), (15, vec![1.0, 0.0]), (20, vec![1.0, 1.0])];
        assert_eq!(r.deployable, want);
        let during: Vec<(u64, Vec<f64>)> = r.evals.iter().map(|e| (e.global_step, e.success.clone())).collect();
        assert_eq!(during[1], (10, vec![0.0, 0.0]), "the evaluations during the tasks are kept as they were");
        assert_eq!(during.len(), 4);
        let none = read_run_evals(&dir.path().join("none")).unwrap();
        assert!(none.evals.is_empty() && none.deployable.is_empty());
    }

    #[test]
    fn figure_titles_count_the_seeds_drawn() {
        assert_eq!(over_seeds(&[3, 3], 3), "mean, band min-max over 3 seeds");
        assert_eq!(over_seeds(&[1], 1), "1 seed");
        assert_eq!(over_seeds(&[1, 1], 3), "1 seed of 3 so far");
        assert_eq!(over_seeds(&[2], 3), "mean, band min-max over 2 seeds of 3 so far");
        assert_eq!(over_seeds(&[1, 2, 2], 3), "mean, band min-max over 1-2 seeds of 3 so far");
    }

    #[test]
    fn thin_keeps_short_lists_and_spaces_long_ones_keeping_both_ends() {
        let xs: Vec<u32> = (0..10).collect();
        assert_eq!(thin(&xs, 10), xs);
        assert_eq!(thin(&xs, 400), xs);
        assert_eq!(thin(&xs, 4), vec![0, 3, 6, 9]);
        assert_eq!(thin(&xs, 2), vec![0, 9]);
        assert_eq!(thin(&xs, 0), vec![0, 9], "at least the ends");
        let long: Vec<u32> = (0..1001).collect();
        let t = thin(&long, 400);
        assert_eq!((t.len(), t[0], t[399]), (400, 0, 1000));
        assert!(t.windows(2).all(|w| w[1] > w[0] && w[1] - w[0] <= 3));
    }
}
