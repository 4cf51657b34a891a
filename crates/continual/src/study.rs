//! The two-task study (the paper's Figure 2), as the paper and its official
//! code run it:
//! - 8 task groups (tasks sharing their first word); every ordered pair of
//!   groups, same-group pairs included (then two DIFFERENT tasks of the
//!   group); the specific (first, second) tasks of a pair are drawn once per
//!   pair from `pair_seed`, so a slice of the study draws the same tasks as
//!   the whole of it;
//! - every task is first learned from scratch in a one-task run (these are
//!   both the top row of the figure and the first-task runs the pairs start
//!   from: one run per task and seed, shared by every pair);
//! - the second task is a ONE-task run that starts from the first task's
//!   final networks and keeps training them with the same single head
//!   (`SequenceConfig::init_from`; the official `--first_task A` run loads
//!   A's policy, critics and target critics, `sac.py` l.316-350, `vpg.py`
//!   l.218-241), with fresh optimisers, temperature and buffer (a new process
//!   in the official code), on the same seed.
//!
//! The plan is a list of runs for the experiment runner
//! ([`crate::experiment`]); [`aggregate`] turns finished runs into the 8x8
//! matrix plus the from-scratch row.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rand::seq::IndexedRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use rl::NetPart;

use crate::config::{Method, SequenceConfig};
use crate::error::{Error, Result};
use crate::experiment::{final_success, read_evals, PlannedRun, Stats};
use crate::store;
use crate::tasks::TaskSet;

/// Left out of the paper's groups. The paper's 8 groups {Button, Door,
/// Faucet, Handle, Plate, Push, Sweep, Window} hold 24 tasks listed in its
/// supplementary material, which we do not have: Meta-World has 25 tasks
/// whose names start with those words (`metaworld::sets::GROUPS`), and we
/// leave out `push-back`, the one of them known not to be learned reliably
/// from scratch in 3M steps (our assumption; a spec can give its own groups).
pub const LEFT_OUT: [&str; 1] = ["push-back"];

/// A named group of tasks.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Group {
    /// Group name (a row and a column of the matrix).
    pub name: String,
    /// Its tasks.
    pub tasks: Vec<String>,
}

/// The paper's groups as [`Group`]s: Meta-World's task groups without [`LEFT_OUT`] (24 tasks).
pub fn paper_groups() -> Vec<Group> {
    metaworld::sets::GROUPS
        .iter()
        .map(|(n, t)| Group {
            name: n.to_string(),
            tasks: t.iter().filter(|t| !LEFT_OUT.contains(t)).map(|s| s.to_string()).collect(),
        })
        .collect()
}

/// What to run of the study.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct StudySpec {
    /// The groups (default: the paper's 8).
    pub groups: Vec<Group>,
    /// First-task groups of the pairs to run (rows; default: all).
    pub rows: Vec<String>,
    /// Second-task groups (columns; default: all).
    pub cols: Vec<String>,
    /// Also run every same-group pair (the diagonal), whatever `rows` says.
    pub diagonal: bool,
    /// Pairs given by their tasks (first, second), run besides the drawn
    /// ones: a follow-up on chosen pairs (more seeds, partial resets). Each
    /// task must be in one of `groups` (its row or column).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub pairs: Vec<(String, String)>,
    /// Seed of the draw of each pair's two tasks (recorded in the plan).
    pub pair_seed: u64,
    /// Seeds of the runs.
    pub seeds: Vec<u64>,
    /// Template of every run: algorithm, budget, evaluation, hyperparameters
    /// (its name, tasks, method, seed and `init_from` are set per run).
    pub base: SequenceConfig,
    /// Partial resets (the paper's ablation of R&D's reset): for each entry,
    /// every pair's second task is run once more from the first task's
    /// networks with those parts at their fresh initialisation instead
    /// (`SequenceConfig::init_reset`). Empty: plain fine-tuning only.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub resets: Vec<Vec<NetPart>>,
}

/// One ordered pair of groups with the tasks drawn for it.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub struct Pair {
    /// First group.
    pub first_group: String,
    /// Second group.
    pub second_group: String,
    /// First task (from the first group).
    pub first: String,
    /// Second task (from the second group; another task when the groups are the same).
    pub second: String,
}

/// Draws the tasks of the pair (groups `a`, `b`: indices into `groups`).
/// The draw depends only on `pair_seed` and the two group indices.
pub fn draw_pair(groups: &[Group], a: usize, b: usize, pair_seed: u64) -> Result<Pair> {
    let (ga, gb) = (&groups[a], &groups[b]);
    let mut rng = ChaCha8Rng::seed_from_u64(crate::seeds::stream(pair_seed, crate::seeds::STUDY_PAIRS));
    rng.set_stream(((a as u64) << 16) | b as u64);
    let first = ga.tasks.choose(&mut rng).ok_or_else(|| Error::Config(format!("study: group {} is empty", ga.name)))?;
    let others: Vec<&String> = gb.tasks.iter().filter(|t| a != b || *t != first).collect();
    let second = others
        .choose(&mut rng)
        .ok_or_else(|| Error::Config(format!("study: group {} needs two tasks for its same-group pair", gb.name)))?;
    Ok(Pair {
        first_group: ga.name.clone(),
        second_group: gb.name.clone(),
        first: first.clone(),
        second: (*second).clone(),
    })
}

impl StudySpec {
    /// The paper's design over `seeds` with `base` as the template: all 64 pairs.
    pub fn paper(base: SequenceConfig, seeds: Vec<u64>) -> Self {
        let groups = paper_groups();
        let all: Vec<String> = groups.iter().map(|g| g.name.clone()).collect();
        Self {
            groups,
            rows: all.clone(),
            cols: all,
            diagonal: true,
            pairs: Vec::new(),
            pair_seed: 0,
            seeds,
            base,
            resets: Vec::new(),
        }
    }

    fn index(&self, name: &str, field: &str) -> Result<usize> {
        self.groups.iter().position(|g| g.name == name).ok_or_else(|| {
            let known: Vec<&str> = self.groups.iter().map(|g| g.name.as_str()).collect();
            Error::Config(format!("study.{field}: unknown group {name:?}; the groups are {}", known.join(", ")))
        })
    }

    /// Checks the groups and tasks.
    pub fn validate(&self, tasks: &dyn TaskSet) -> Result<()> {
        if self.groups.is_empty() || self.seeds.is_empty() {
            return Err(Error::Config("study: needs at least one group and one seed".into()));
        }
        for g in &self.groups {
            for (i, t) in g.tasks.iter().enumerate() {
                tasks.check(t).map_err(|e| Error::Config(format!("study.groups.{}[{i}]: {e}", g.name)))?;
            }
        }
        for r in &self.rows {
            self.index(r, "rows")?;
        }
        for c in &self.cols {
            self.index(c, "cols")?;
        }
        if self.base.method != Method::Finetune || self.base.init_from.is_some() || !self.base.init_reset.is_empty() {
            return Err(Error::Config(
                "study.base: the two-task study fine-tunes (method finetune, no init_from or init_reset of its own)"
                    .into(),
            ));
        }
        for (i, r) in self.resets.iter().enumerate() {
            if r.is_empty() {
                return Err(Error::Config(format!(
                    "study.resets[{i}]: name at least one part (actor, critic, log_std)"
                )));
            }
            if self.resets[..i].contains(r) {
                return Err(Error::Config(format!("study.resets[{i}]: given twice")));
            }
            // The pairs' configs check the rest (log_std with PPO only, ...).
            let mut c = self.base.clone();
            c.init_from = Some(String::new());
            c.init_reset = r.clone();
            c.validate(tasks).map_err(|e| Error::Config(format!("study.resets[{i}]: {e}")))?;
        }
        Ok(())
    }

    /// The group holding `task`.
    fn group_of(&self, task: &str, what: &str) -> Result<&str> {
        self.groups
            .iter()
            .find(|g| g.tasks.iter().any(|t| t == task))
            .map(|g| g.name.as_str())
            .ok_or_else(|| Error::Config(format!("study.pairs: {what} task {task:?} is in none of the groups")))
    }

    /// The ordered pairs to run, with their tasks: the drawn ones in
    /// row-major order, then the given `pairs` not drawn already.
    pub fn pairs(&self) -> Result<Vec<Pair>> {
        let mut out = self.drawn_pairs()?;
        for (first, second) in &self.pairs {
            if first == second {
                return Err(Error::Config(format!("study.pairs: {first} -> {first}: a pair needs two tasks")));
            }
            let p = Pair {
                first_group: self.group_of(first, "first")?.to_string(),
                second_group: self.group_of(second, "second")?.to_string(),
                first: first.clone(),
                second: second.clone(),
            };
            if !out.contains(&p) {
                out.push(p);
            }
        }
        Ok(out)
    }

    fn drawn_pairs(&self) -> Result<Vec<Pair>> {
        let mut out = Vec::new();
        let n = self.groups.len();
        for a in 0..n {
            for b in 0..n {
                let (ga, gb) = (&self.groups[a].name, &self.groups[b].name);
                let in_slice = self.rows.contains(ga) && self.cols.contains(gb);
                if in_slice || (self.diagonal && a == b) {
                    out.push(draw_pair(&self.groups, a, b, self.pair_seed)?);
                }
            }
        }
        Ok(out)
    }

    /// Every run: one from-scratch run per task (of every group in `cols`,
    /// for the top row, and every first task of a pair) and seed, then one
    /// run per pair and seed that starts from its first task's run.
    /// `runs_dir` makes `init_from` an absolute path.
    pub fn plan(&self, runs_dir: &Path, tasks: &dyn TaskSet) -> Result<Vec<PlannedRun>> {
        self.validate(tasks)?;
        let pairs = self.pairs()?;
        let mut scratch: Vec<String> = Vec::new();
        let mut add = |t: &String| {
            if !scratch.contains(t) {
                scratch.push(t.clone());
            }
        };
        for g in self.groups.iter().filter(|g| self.cols.contains(&g.name)) {
            g.tasks.iter().for_each(&mut add);
        }
        for p in &pairs {
            add(&p.first);
            add(&p.second);
        }
        let mut runs = Vec::new();
        for &seed in &self.seeds {
            for t in &scratch {
                runs.push(PlannedRun::new(scratch_id(t, seed), self.one_task(t, seed, None)));
            }
            for p in &pairs {
                let from = scratch_id(&p.first, seed);
                let src = runs_dir.join(&from).to_string_lossy().into_owned();
                let mut r =
                    PlannedRun::new(pair_id(p, seed), self.one_task(&p.second, seed, Some((&p.first, src.clone()))));
                r.after = Some(from.clone());
                runs.push(r);
                for reset in &self.resets {
                    let mut c = self.one_task(&p.second, seed, Some((&p.first, src.clone())));
                    c.name = format!("{}{}", c.name, reset_suffix(reset));
                    c.init_reset = reset.clone();
                    let mut r = PlannedRun::new(reset_id(p, reset, seed), c);
                    r.after = Some(from.clone());
                    runs.push(r);
                }
            }
        }
        Ok(runs)
    }

    /// A one-task run of `task`, from scratch or from `(first task, its run's directory)`.
    fn one_task(&self, task: &str, seed: u64, from: Option<(&str, String)>) -> SequenceConfig {
        let mut c = self.base.clone();
        c.name = match &from {
            Some((first, _)) => format!("{first}--{task}"),
            None => format!("{task}-scratch"),
        };
        c.tasks = vec![task.to_string()];
        c.method = Method::Finetune;
        c.seed = seed;
        c.init_from = from.map(|(_, dir)| dir);
        c
    }
}

/// Run id of task `t` learned from scratch.
pub fn scratch_id(t: &str, seed: u64) -> String {
    format!("scratch/{t}_s{seed}")
}

/// Run id of a pair.
pub fn pair_id(p: &Pair, seed: u64) -> String {
    format!("pair/{}--{}_s{seed}", p.first, p.second)
}

/// `+reset-<part>-<part>` for a partial reset's run names and ids.
fn reset_suffix(reset: &[NetPart]) -> String {
    let names: Vec<&str> = reset.iter().map(|p| p.name()).collect();
    format!("+reset-{}", names.join("-"))
}

/// Run id of a pair's second task run with the parts `reset` at their fresh initialisation.
pub fn reset_id(p: &Pair, reset: &[NetPart], seed: u64) -> String {
    format!("pair/{}--{}{}_s{seed}", p.first, p.second, reset_suffix(reset))
}

/// One cell of the matrix (or of the from-scratch row).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Cell {
    /// The tasks it averages (for a pair: "first -> second").
    pub tasks: Vec<String>,
    /// Final success of every finished run in it, one per (task, seed).
    pub values: Vec<f64>,
    /// Mean, interval and count of `values`.
    pub stats: Option<Stats>,
}

/// The study's aggregated results.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct StudyResult {
    /// Group names (matrix rows and columns).
    pub groups: Vec<String>,
    /// The pairs and their tasks.
    pub pairs: Vec<Pair>,
    /// `matrix[a][b]`: success on the second task after fine-tuning from the
    /// first (groups a, b), over seeds; `None` where not run.
    pub matrix: Vec<Vec<Option<Cell>>>,
    /// `scratch[b]`: success of every task of group b learned from scratch,
    /// over tasks and seeds (the figure's top row).
    pub scratch: Vec<Cell>,
    /// Per task from scratch, over seeds.
    pub scratch_per_task: BTreeMap<String, Cell>,
    /// The partial resets (`StudySpec::resets`), one row per pair; empty without them.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub resets: Vec<ResetRow>,
    /// Runs finished / planned.
    pub finished_runs: usize,
    /// Runs planned.
    pub planned_runs: usize,
}

/// One pair's second task from scratch, fine-tuned, and fine-tuned after
/// each partial reset, seed by seed.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ResetRow {
    /// The pair.
    pub pair: Pair,
    /// Seeds, in the order of every arm's `runs`.
    pub seeds: Vec<u64>,
    /// The arms: `from scratch`, `fine-tuning`, then `reset <parts>` per `StudySpec::resets` entry.
    pub arms: Vec<ResetArm>,
}

/// One arm of a [`ResetRow`].
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ResetArm {
    /// `from scratch`, `fine-tuning` or `reset actor`, `reset critic-log_std`, ...
    pub arm: String,
    /// The parts reset (empty for fine-tuning and from scratch).
    pub reset: Vec<NetPart>,
    /// Per seed: (env steps into the second task, online success) at every
    /// evaluation (the last one is the final success); `None` where not finished.
    pub runs: Vec<Option<Vec<(u64, f64)>>>,
    /// Final success over the finished seeds.
    pub stats: Option<Stats>,
}

/// Aggregates the finished runs (run `id`'s files in `dir_of(id)`) into the matrix and writes
/// `study.json`, `two_task_matrix.png` and `summary.md` to `out`.
pub fn aggregate(spec: &StudySpec, dir_of: &dyn Fn(&str) -> PathBuf, out: &Path) -> Result<StudyResult> {
    let pairs = spec.pairs()?;
    let n = spec.groups.len();
    let mut finished_runs = 0usize;
    let mut planned_runs = 0usize;
    let mut read = |id: &str| -> Result<Option<f64>> {
        planned_runs += 1;
        let v = final_success(&dir_of(id))?;
        finished_runs += v.is_some() as usize;
        Ok(v)
    };
    let mut scratch_per_task = BTreeMap::new();
    let mut scratch = Vec::new();
    let mut want: Vec<String> = Vec::new();
    for g in &spec.groups {
        let in_cols = spec.cols.contains(&g.name);
        for t in &g.tasks {
            let used = in_cols || pairs.iter().any(|p| &p.first == t || &p.second == t);
            if used && !want.contains(t) {
                want.push(t.clone());
            }
        }
    }
    for t in &want {
        let mut values = Vec::new();
        for &s in &spec.seeds {
            if let Some(v) = read(&scratch_id(t, s))? {
                values.push(v);
            }
        }
        scratch_per_task.insert(t.clone(), Cell { tasks: vec![t.clone()], stats: Stats::of(&values), values });
    }
    for g in &spec.groups {
        let mut values = Vec::new();
        let mut ts = Vec::new();
        for t in &g.tasks {
            if let Some(c) = scratch_per_task.get(t) {
                values.extend(&c.values);
                ts.push(t.clone());
            }
        }
        scratch.push(Cell { tasks: ts, stats: Stats::of(&values), values });
    }
    let mut matrix = vec![vec![None; n]; n];
    for p in &pairs {
        let a = spec.index(&p.first_group, "rows")?;
        let b = spec.index(&p.second_group, "cols")?;
        let mut values = Vec::new();
        for &s in &spec.seeds {
            if let Some(v) = read(&pair_id(p, s))? {
                values.push(v);
            }
        }
        matrix[a][b] =
            Some(Cell { tasks: vec![format!("{} -> {}", p.first, p.second)], stats: Stats::of(&values), values });
    }
    let mut resets = Vec::new();
    if !spec.resets.is_empty() {
        for p in &pairs {
            let mut arms = Vec::new();
            let mut arm = |name: String, reset: Vec<NetPart>, id: &dyn Fn(u64) -> String| -> Result<()> {
                let mut runs = Vec::new();
                let mut finals = Vec::new();
                for &seed in &spec.seeds {
                    let dir = dir_of(&id(seed));
                    let curve = match final_success(&dir)? {
                        Some(v) => {
                            finals.push(v);
                            Some(read_evals(&dir)?.iter().map(|e| (e.task_step, e.online)).collect())
                        }
                        None => None,
                    };
                    runs.push(curve);
                }
                arms.push(ResetArm { arm: name, reset, runs, stats: Stats::of(&finals) });
                Ok(())
            };
            arm("from scratch".into(), Vec::new(), &|seed| scratch_id(&p.second, seed))?;
            arm("fine-tuning".into(), Vec::new(), &|seed| pair_id(p, seed))?;
            for r in &spec.resets {
                let names: Vec<&str> = r.iter().map(|x| x.name()).collect();
                arm(format!("reset {}", names.join("+")), r.clone(), &|seed| reset_id(p, r, seed))?;
                planned_runs += spec.seeds.len();
            }
            resets.push(ResetRow { pair: p.clone(), seeds: spec.seeds.clone(), arms });
        }
        finished_runs += resets
            .iter()
            .flat_map(|r| r.arms.iter().filter(|a| !a.reset.is_empty()))
            .map(|a| a.runs.iter().filter(|r| r.is_some()).count())
            .sum::<usize>();
    }
    let groups: Vec<String> = spec.groups.iter().map(|g| g.name.clone()).collect();
    let res = StudyResult {
        groups: groups.clone(),
        pairs,
        matrix,
        scratch,
        scratch_per_task,
        resets,
        finished_runs,
        planned_runs,
    };
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    store::write_atomic(&out.join("study.json"), serde_json::to_string_pretty(&res)?.as_bytes())?;
    let mean = |c: Option<&Cell>| c.and_then(|c| c.stats.as_ref()).map_or(f64::NAN, |s| s.mean);
    let mut values = vec![res.scratch.iter().map(|c| mean(Some(c))).collect::<Vec<f64>>()];
    for row in &res.matrix {
        values.push(row.iter().map(|c| mean(c.as_ref())).collect());
    }
    let mut rows = vec!["from scratch".to_string()];
    rows.extend(groups.iter().map(|g| format!("after {g}")));
    report::heatmap(
        &out.join("two_task_matrix.png"),
        &format!("{}: success on the 2nd task (cols) after the 1st (rows)", spec.base.algo.name()),
        &rows,
        &groups,
        &values,
    )?;
    if !res.resets.is_empty() {
        plot_resets(spec, &res.resets, &out.join("partial_resets.png"))?;
    }
    store::write_atomic(&out.join("summary.md"), summary_md(spec, &res).as_bytes())?;
    Ok(res)
}

/// `partial_resets.png` (and `.svg`): one panel per pair, one line per arm
/// (the second task's online success over its env steps: mean and min-max
/// band over the finished seeds).
fn plot_resets(spec: &StudySpec, rows: &[ResetRow], png: &Path) -> Result<()> {
    let panels: Vec<report::Panel> = rows
        .iter()
        .map(|r| report::Panel {
            title: format!("{} -> {}", r.pair.first, r.pair.second),
            series: r
                .arms
                .iter()
                .filter(|a| a.runs.iter().any(Option::is_some))
                .map(|a| {
                    let pts: Vec<Vec<(f64, f64)>> =
                        a.runs.iter().flatten().map(|c| c.iter().map(|&(x, y)| (x as f64, y)).collect()).collect();
                    report::BandSeries { name: a.arm.clone(), points: crate::experiment::band(&pts) }
                })
                .collect(),
        })
        .filter(|p| !p.series.is_empty())
        .collect();
    if panels.is_empty() {
        return Ok(());
    }
    let title = format!("{}: the second task after a partial reset (mean, min-max over seeds)", spec.base.algo.name());
    Ok(report::panels(
        png,
        &title,
        "env steps on the second task",
        "success rate",
        &panels,
        2,
        Some((-0.02, 1.02)),
        &[],
    )?)
}

/// `0`, `1`, else two decimals (a success rate in a curve).
fn short(v: f64) -> String {
    if v == 0.0 || v == 1.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.2}")
    }
}

fn summary_md(spec: &StudySpec, r: &StudyResult) -> String {
    let cell = |c: Option<&Cell>| match c.and_then(|c| c.stats.as_ref()) {
        Some(s) => format!("{:.2} (n={})", s.mean, s.n),
        None => "-".into(),
    };
    let mut s = format!(
        "# Two-task study: {}, {} env steps per task, seeds {:?}, pair seed {}\n\n{} of {} runs finished.\n\n",
        spec.base.algo.name(),
        spec.base.steps_per_task,
        spec.seeds,
        spec.pair_seed,
        r.finished_runs,
        r.planned_runs
    );
    s.push_str(&format!("| first \\ second | {} |\n|---|{}\n", r.groups.join(" | "), "---|".repeat(r.groups.len())));
    s.push_str(&format!(
        "| from scratch | {} |\n",
        r.scratch.iter().map(|c| cell(Some(c))).collect::<Vec<_>>().join(" | ")
    ));
    for (g, row) in r.groups.iter().zip(&r.matrix) {
        s.push_str(&format!("| {g} | {} |\n", row.iter().map(|c| cell(c.as_ref())).collect::<Vec<_>>().join(" | ")));
    }
    s.push_str("\nPairs (first -> second):\n");
    for p in &r.pairs {
        s.push_str(&format!("- {} -> {}: {} -> {}\n", p.first_group, p.second_group, p.first, p.second));
    }
    if let Some(first) = r.resets.first() {
        s.push_str(
            "\n## Partial resets at the switch\n\nSecond task's online success at the end (and at every \
             evaluation, in order), per seed: from scratch, fine-tuned from the first task, and fine-tuned with \
             the named parts at their fresh initialisation.\n\n",
        );
        let arms: Vec<&str> = first.arms.iter().map(|a| a.arm.as_str()).collect();
        s.push_str(&format!("| pair | seed | {} |\n|---|---|{}\n", arms.join(" | "), "---|".repeat(arms.len())));
        for row in &r.resets {
            for (k, seed) in row.seeds.iter().enumerate() {
                let cells: Vec<String> = row
                    .arms
                    .iter()
                    .map(|a| match &a.runs[k] {
                        Some(c) => format!(
                            "{:.2} ({})",
                            c.last().map_or(f64::NAN, |p| p.1),
                            c.iter().map(|&(_, v)| short(v)).collect::<Vec<_>>().join(" ")
                        ),
                        None => "-".into(),
                    })
                    .collect();
                s.push_str(&format!(
                    "| {} -> {} | {seed} | {} |\n",
                    row.pair.first,
                    row.pair.second,
                    cells.join(" | ")
                ));
            }
        }
    }
    s
}
