//! `crl experiment FILE`: runs an experiment spec (`launch_configs/experiments/`)
//! as independent processes, `--jobs` at a time; skips finished runs, resumes
//! interrupted ones from their checkpoints, shows progress (`--status`), and
//! aggregates over seeds into `results/<experiment>/`. `crl study` writes a
//! two-task-study spec and runs it the same way.
//!
//! Running the same command again after any interruption continues where it
//! stopped: every run is a sequence run in `<runs_dir>/<id>` with its own
//! checkpoint (one at every evaluation), and its lock (`run.lock`) tells a
//! running run from a stopped one.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context, Result};
use clap::Args;
use serde::Deserialize;

use continual::experiment::{self, Design, Experiment, PlannedRun, RunProgress, SequenceEntry};
use continual::study::{Group, StudySpec};
use continual::{MetaWorldTasks, TaskSet, ToyTasks};

use crate::launch_config::{self, Overrides};

/// An experiment spec as written (YAML). Paths are relative to the spec file,
/// except `results_dir` (relative to the current directory, the checkout).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSpec {
    /// Experiment name.
    pub name: String,
    /// Runs directory: absolute, or relative to `$CRL_RUNS` (default
    /// `$XDG_CACHE_HOME/crl/runs`, i.e. `~/.cache/crl/runs`). Default: the name.
    #[serde(default)]
    pub runs_dir: Option<String>,
    /// Where aggregated results go. Default: `results/<name>`.
    #[serde(default)]
    pub results_dir: Option<String>,
    /// `metaworld` (default) or `toy` (the built-in point-mass tasks, for tests).
    #[serde(default)]
    pub task_set: Option<String>,
    /// Seeds of every run.
    pub seeds: Vec<u64>,
    /// Applied to every run's config.
    #[serde(default)]
    pub overrides: Overrides,
    /// Sequence entries (each x every seed) ...
    #[serde(default)]
    pub sequences: Vec<RawEntry>,
    /// ... or the two-task study.
    #[serde(default)]
    pub study: Option<RawStudy>,
}

/// One sequence entry.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawEntry {
    /// Entry id (runs are `<id>_s<seed>`). Default: the config's name.
    #[serde(default)]
    pub id: Option<String>,
    /// A launch config (`launch_configs/*.yaml`) ...
    #[serde(default)]
    pub config: Option<String>,
    /// ... or the continual runner's config inline (any task set).
    #[serde(default)]
    pub sequence: Option<continual::SequenceConfig>,
    /// Entry whose run of the same seed gives this one's R_single (an R&D entry).
    #[serde(default)]
    pub reference: Option<String>,
}

/// The two-task study.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawStudy {
    /// `sac` or `ppo` (when no `config` is given).
    #[serde(default)]
    pub algo: Option<String>,
    /// A launch config as the template of every run (its tasks and method are replaced) ...
    #[serde(default)]
    pub config: Option<String>,
    /// ... or the runner's config inline.
    #[serde(default)]
    pub sequence: Option<continual::SequenceConfig>,
    /// Groups: some of the paper's 8 by name, or your own (name -> tasks).
    /// Default: the paper's 8 with their 24 tasks.
    #[serde(default)]
    pub groups: Option<RawGroups>,
    /// First-task groups to run (default: all).
    #[serde(default)]
    pub rows: Option<Vec<String>>,
    /// Second-task groups (default: all).
    #[serde(default)]
    pub cols: Option<Vec<String>>,
    /// Run the same-group pairs of every group too (default: true).
    #[serde(default)]
    pub diagonal: Option<bool>,
    /// Seed of the per-pair task draw (default 0).
    #[serde(default)]
    pub pair_seed: u64,
    /// Pairs given by their tasks, `[first, second]`, run besides the drawn
    /// ones; with `pairs`, `rows` and `cols` default to none and `diagonal`
    /// to false (only the given pairs, their tasks from scratch).
    #[serde(default)]
    pub pairs: Vec<(String, String)>,
    /// Partial resets: each entry (a list of `actor`, `critic`, `log_std`)
    /// runs every pair's second task once more with those parts of the first
    /// task's networks at their fresh initialisation (default: none).
    #[serde(default)]
    pub resets: Vec<Vec<rl::NetPart>>,
}

/// The study's groups in a spec.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
pub enum RawGroups {
    /// Some of the paper's groups, by name.
    Names(Vec<String>),
    /// Groups of your own.
    Custom(BTreeMap<String, Vec<String>>),
}

/// Default runs root: `$CRL_RUNS`, else `$XDG_CACHE_HOME/crl/runs`, else `~/.cache/crl/runs`.
pub fn runs_root() -> PathBuf {
    if let Some(p) = std::env::var_os("CRL_RUNS") {
        return PathBuf::from(p);
    }
    let cache = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .unwrap_or_else(|| PathBuf::from(".cache"));
    cache.join("crl").join("runs")
}

fn task_set(name: Option<&str>) -> Result<&'static dyn TaskSet> {
    match name.unwrap_or("metaworld") {
        "metaworld" => Ok(&MetaWorldTasks),
        "toy" => Ok(&ToyTasks),
        other => bail!("task_set: unknown {other:?}; expected metaworld or toy"),
    }
}

/// A loaded spec: the experiment and its task set.
pub struct Loaded {
    pub exp: Experiment,
    pub tasks: &'static dyn TaskSet,
    pub spec_path: PathBuf,
}

fn resolve_config(
    base: &Path,
    file: Option<&str>,
    inline: Option<continual::SequenceConfig>,
    what: &str,
) -> Result<Option<continual::SequenceConfig>> {
    match (file, inline) {
        (Some(_), Some(_)) => bail!("{what}: give config or sequence, not both"),
        (Some(f), None) => {
            let p = base.join(f);
            Ok(Some(launch_config::load(&p).with_context(|| format!("{what}.config"))?.sequence))
        }
        (None, s) => Ok(s),
    }
}

/// Reads, validates and resolves a spec file.
pub fn load(path: &Path, runs_dir: Option<&Path>, results_dir: Option<&Path>) -> Result<Loaded> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    // YAML merge keys (`<<: *base`) let entries share a config.
    let mut v: serde_yaml_ng::Value = serde_yaml_ng::from_str(&text).map_err(|e| anyhow!("{}: {e}", path.display()))?;
    v.apply_merge().map_err(|e| anyhow!("{}: {e}", path.display()))?;
    let raw: RawSpec = serde_yaml_ng::from_value(v).map_err(|e| anyhow!("{}: {e}", path.display()))?;
    let spec_path = path.canonicalize().with_context(|| format!("{}", path.display()))?;
    let base = spec_path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let ctx = || format!("{}: invalid experiment spec", path.display());
    if raw.name.trim().is_empty() || raw.name.contains('/') {
        bail!("{}: name: must be a non-empty file name", path.display());
    }
    let tasks = task_set(raw.task_set.as_deref()).with_context(ctx)?;
    let runs_dir = match (runs_dir, &raw.runs_dir) {
        (Some(d), _) => d.to_path_buf(),
        (None, Some(d)) if Path::new(d).is_absolute() => PathBuf::from(d),
        (None, Some(d)) => runs_root().join(d),
        (None, None) => runs_root().join(&raw.name),
    };
    let runs_dir = std::path::absolute(&runs_dir)?;
    let results_dir = match (results_dir, &raw.results_dir) {
        (Some(d), _) => d.to_path_buf(),
        (None, Some(d)) => PathBuf::from(d),
        (None, None) => PathBuf::from("results").join(&raw.name),
    };
    let design = match (raw.sequences.is_empty(), raw.study) {
        (false, Some(_)) => bail!("{}: give sequences or study, not both", path.display()),
        (true, None) => bail!("{}: nothing to run: give sequences or study", path.display()),
        (false, None) => {
            let mut entries = Vec::new();
            for (i, e) in raw.sequences.into_iter().enumerate() {
                let what = format!("sequences[{i}]");
                let mut c = resolve_config(&base, e.config.as_deref(), e.sequence, &what)
                    .with_context(ctx)?
                    .ok_or_else(|| anyhow!("{}: {what}: needs config or sequence", path.display()))?;
                raw.overrides.apply(&mut c);
                let id = e.id.unwrap_or_else(|| c.name.clone());
                if id.is_empty() || id.contains('/') {
                    bail!("{}: {what}.id: must be a non-empty file name", path.display());
                }
                entries.push(SequenceEntry { id, config: c, reference: e.reference });
            }
            Design::Sequences { entries, seeds: raw.seeds }
        }
        (true, Some(s)) => {
            let algo: continual::Algo = match &s.algo {
                Some(a) => serde_json::from_value(serde_json::Value::String(a.clone()))
                    .map_err(|_| anyhow!("{}: study.algo: unknown {a:?}; expected sac or ppo", path.display()))?,
                None => continual::Algo::Sac,
            };
            let mut b = resolve_config(&base, s.config.as_deref(), s.sequence, "study")
                .with_context(ctx)?
                .unwrap_or_else(|| {
                    continual::SequenceConfig::new("two-task", &["push"], continual::Method::Finetune, algo, 3_000_000)
                });
            if s.algo.is_some() && b.algo != algo {
                bail!("{}: study.algo is {algo:?} but its config says {:?}", path.display(), b.algo);
            }
            b.method = continual::Method::Finetune;
            raw.overrides.apply(&mut b);
            let mut spec = StudySpec::paper(b, raw.seeds);
            match s.groups {
                None => {}
                Some(RawGroups::Custom(g)) => {
                    spec.groups = g.into_iter().map(|(name, tasks)| Group { name, tasks }).collect();
                }
                Some(RawGroups::Names(names)) => {
                    let mut keep = Vec::new();
                    for n in &names {
                        let g = spec.groups.iter().find(|g| &g.name == n).ok_or_else(|| {
                            anyhow!(
                                "{}: study.groups: unknown group {n:?}; the paper's are {}",
                                path.display(),
                                metaworld::sets::GROUPS.map(|g| g.0).join(", ")
                            )
                        })?;
                        keep.push(g.clone());
                    }
                    spec.groups = keep;
                }
            }
            let given = !s.pairs.is_empty();
            spec.rows = if given { Vec::new() } else { spec.groups.iter().map(|g| g.name.clone()).collect() };
            spec.cols = spec.rows.clone();
            if let Some(r) = s.rows {
                spec.rows = r;
            }
            if let Some(c) = s.cols {
                spec.cols = c;
            }
            spec.diagonal = s.diagonal.unwrap_or(!given);
            spec.pairs = s.pairs;
            spec.pair_seed = s.pair_seed;
            spec.resets = s.resets;
            Design::Study(spec)
        }
    };
    let exp = Experiment { name: raw.name, runs_dir, results_dir, design };
    exp.plan(tasks).map_err(|e| anyhow!("{}: {e}", path.display()))?;
    Ok(Loaded { exp, tasks, spec_path })
}

#[derive(Debug, Args)]
pub struct ExperimentArgs {
    /// Experiment spec (launch_configs/experiments/*.yaml).
    spec: PathBuf,
    /// Runs at a time (default: the number of cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Show what is done, running and left (with an ETA) and exit.
    #[arg(long)]
    status: bool,
    /// List the planned runs and exit.
    #[arg(long)]
    plan: bool,
    /// Only aggregate what has finished into the results directory.
    #[arg(long)]
    aggregate: bool,
    /// Override the spec's runs directory.
    #[arg(long)]
    runs_dir: Option<PathBuf>,
    /// Override the spec's results directory.
    #[arg(long)]
    results_dir: Option<PathBuf>,
    /// Run again the runs the results directory records as finished when
    /// their checkpoints are gone (default: bring them back as they are
    /// recorded; see `restored` in `--status`).
    #[arg(long)]
    rerun_recorded: bool,
    /// Resume runs whose stored config lacks only fields added to the code
    /// since they started: those take their defaults. Applied only where that
    /// gives exactly the run's current config; the old file is kept as
    /// `config.before-upgrade.json` and the upgrade is recorded in `provenance.json`.
    #[arg(long)]
    upgrade_configs: bool,
    /// Write the experiment as job scripts for a cluster scheduler instead of
    /// running it here (`slurm`: array jobs, one task per run, and a
    /// `submit.sh`; see `--emit-dir`). `--jobs` then caps the array tasks
    /// running at once.
    #[arg(long, value_enum)]
    emit: Option<Emit>,
    /// Where `--emit` writes (default: `<runs_dir>/slurm`).
    #[arg(long, requires = "emit")]
    emit_dir: Option<PathBuf>,
    /// Run only this run (an id from `--plan`), here in this process, and
    /// exit: what the driver starts for each run and a Slurm array task
    /// calls. It resumes from the run's checkpoints, refuses a run that
    /// another process holds or whose first task (`after`) has not finished,
    /// and does not aggregate (run `--aggregate` after). Use it to choose
    /// which runs a machine's cores get, one invocation per core.
    #[arg(long, value_name = "ID", conflicts_with_all = ["status", "plan", "aggregate", "emit"])]
    run: Option<String>,
}

/// The schedulers `--emit` writes for.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum Emit {
    /// Slurm (sbatch array jobs with dependencies).
    Slurm,
}

pub fn run(a: ExperimentArgs) -> Result<()> {
    let l = load(&a.spec, a.runs_dir.as_deref(), a.results_dir.as_deref())?;
    let plan = l.exp.plan(l.tasks)?;
    if let Some(id) = &a.run {
        return run_one(&l, &plan, id, a.upgrade_configs);
    }
    if let Some(Emit::Slurm) = a.emit {
        std::fs::create_dir_all(&l.exp.runs_dir)?;
        let bin = pinned_binary(&l.exp.runs_dir)?;
        let results_dir = std::path::absolute(&l.exp.results_dir)?;
        let paths = crate::slurm_cmd::JobPaths {
            name: &l.exp.name,
            spec: &l.spec_path,
            runs_dir: &l.exp.runs_dir,
            results_dir: &results_dir,
            bin: &bin,
        };
        let dir = a.emit_dir.clone().unwrap_or_else(|| l.exp.runs_dir.join("slurm"));
        let e = crate::slurm_cmd::emit(&paths, &plan, &dir, a.jobs, a.upgrade_configs)?;
        let sizes: Vec<String> = e.stages.iter().map(|s| s.len().to_string()).collect();
        println!(
            "{}: {} runs in {} stage(s) of {} runs, job scripts in {}\nsubmit with: {}/submit.sh [SBATCH ARGS...]",
            l.exp.name,
            plan.len(),
            e.stages.len(),
            sizes.join(" + "),
            e.dir.display(),
            e.dir.display()
        );
        return Ok(());
    }
    let jobs = a.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1);
    if !a.plan && !a.rerun_recorded {
        let back = l.exp.restore_recorded(&plan)?;
        if !back.is_empty() {
            eprintln!(
                "{}: {} finished run(s) brought back from {} (no checkpoint here; --rerun-recorded runs them again)",
                l.exp.name,
                back.len(),
                l.exp.results_dir.join("runs").display()
            );
        }
    }
    if a.plan {
        for r in &plan {
            let after = r.after.as_deref().map(|x| format!(" (after {x})")).unwrap_or_default();
            println!("{}  {}{after}", r.id, experiment::describe(r));
        }
        println!("{} runs in {}", plan.len(), l.exp.runs_dir.display());
        return Ok(());
    }
    if a.status {
        print_status(&l, &plan, jobs)?;
        return Ok(());
    }
    if !a.aggregate {
        schedule(&l, &a, &plan, jobs)?;
    }
    l.exp.aggregate(l.tasks)?;
    write_provenance(&l, &plan)?;
    print_status(&l, &plan, jobs)?;
    if let Ok(md) = std::fs::read_to_string(l.exp.results_dir.join("summary.md")) {
        println!("\n{md}");
    }
    println!("results: {}", l.exp.results_dir.display());
    let failed = statuses(&l, &plan)?.iter().filter(|p| !p.finished).count();
    if failed > 0 && !a.aggregate {
        bail!("{failed} run(s) did not finish: see their logs in {}", l.exp.runs_dir.display());
    }
    Ok(())
}

fn statuses(l: &Loaded, plan: &[PlannedRun]) -> Result<Vec<RunProgress>> {
    plan.iter().map(|r| Ok(experiment::progress(r, &l.exp.run_dir(&r.id))?)).collect()
}

fn fmt_steps(n: u64) -> String {
    match n {
        0..=9_999 => n.to_string(),
        10_000..=9_999_999 => format!("{:.0}k", n as f64 / 1e3),
        _ => format!("{:.2}M", n as f64 / 1e6),
    }
}

fn fmt_secs(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    format!("{}h{:02}m", s / 3600, (s % 3600) / 60)
}

fn print_status(l: &Loaded, plan: &[PlannedRun], jobs: usize) -> Result<()> {
    let st = statuses(l, plan)?;
    let mut count: BTreeMap<&str, usize> = BTreeMap::new();
    println!("{:<48} {:<8} {:>7} {:>20} {:>6} {:>8}", "run", "state", "tasks", "env steps", "done", "time");
    for p in &st {
        *count.entry(p.state()).or_default() += 1;
        let steps = format!("{}/{}", fmt_steps(p.global_step), fmt_steps(p.total_steps));
        let pct = 100.0 * p.global_step as f64 / p.total_steps.max(1) as f64;
        println!(
            "{:<48} {:<8} {:>7} {:>20} {:>5.1}% {:>8}",
            p.id,
            p.state(),
            format!("{}/{}", p.completed, p.tasks),
            steps,
            pct,
            fmt_secs(p.elapsed_secs)
        );
    }
    // ETA: the steps left at the mean throughput of the runs measured so far, `jobs` at a time.
    let measured: Vec<f64> =
        st.iter().filter(|p| p.elapsed_secs > 60.0).map(|p| p.global_step as f64 / p.elapsed_secs).collect();
    let left: u64 = st.iter().map(|p| p.total_steps.saturating_sub(p.global_step)).sum();
    let spent: f64 = st.iter().map(|p| p.elapsed_secs).sum();
    let eta = if measured.is_empty() {
        "unknown (no run measured yet)".to_string()
    } else {
        let rate = measured.iter().sum::<f64>() / measured.len() as f64;
        format!(
            "~{} at {:.0} env steps/s per run, {jobs} at a time ({:.1} core-hours left)",
            fmt_secs(left as f64 / rate / jobs.min(st.iter().filter(|p| !p.finished).count()).max(1) as f64),
            rate,
            left as f64 / rate / 3600.0
        )
    };
    let parts: Vec<String> = count.iter().map(|(k, v)| format!("{v} {k}")).collect();
    // Reruns of recorded runs, and whether they gave the same bits.
    let (mut same, mut differ) = (Vec::new(), Vec::new());
    for r in plan {
        let p = l.exp.run_dir(&r.id).join(experiment::REPRODUCED);
        if let Ok(v) = std::fs::read(&p)
            .map_err(anyhow::Error::from)
            .and_then(|b| Ok(serde_json::from_slice::<serde_json::Value>(&b)?))
        {
            if v["identical"] == true {
                same.push(r.id.clone())
            } else {
                differ.push(r.id.clone())
            }
        }
    }
    if !same.is_empty() || !differ.is_empty() {
        println!(
            "reruns of recorded runs: {} identical to their record, {} differ{}",
            same.len(),
            differ.len(),
            if differ.is_empty() { String::new() } else { format!(": {}", differ.join(", ")) }
        );
    }
    println!(
        "{}: {} runs: {}; {:.1} core-hours spent; ETA {eta}",
        l.exp.name,
        st.len(),
        parts.join(", "),
        spent / 3600.0
    );
    Ok(())
}

/// Machine and build facts recorded with every run and result. Runs are
/// compared across machines (`reproduced.json`) and machines of one name have
/// come with different CPUs (an "AMD EPYC" with AVX2 only, another with
/// AVX-512), so the CPU's family, model and vector extensions are kept beside
/// its name.
fn machine() -> serde_json::Value {
    let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    // The first processor's block: every core of these machines is the same.
    let field = |name: &str| {
        cpuinfo
            .lines()
            .take_while(|l| !l.trim().is_empty())
            .find(|l| l.split(':').next().is_some_and(|k| k.trim() == name))
            .map(|l| l.split_once(':').map_or("", |(_, v)| v).trim().to_string())
    };
    let flags = field("flags").unwrap_or_default();
    let simd: Vec<&str> = ["sse4_2", "avx", "fma", "avx2", "avx512f"]
        .into_iter()
        .filter(|f| flags.split_whitespace().any(|x| x == *f))
        .collect();
    let host = std::fs::read_to_string("/etc/hostname").map(|h| h.trim().to_string()).unwrap_or_default();
    serde_json::json!({
        "cpu": field("model name").unwrap_or_else(|| "unknown".into()),
        "cpu_family": field("cpu family"),
        "cpu_model": field("model"),
        "simd": simd,
        "cores": std::thread::available_parallelism().map_or(1, |n| n.get()),
        "host": host,
        "commit": env!("CRL_GIT_COMMIT"),
        "crl": env!("CARGO_PKG_VERSION"),
    })
}

fn now_utc() -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    format!("{secs} (unix seconds)")
}

fn write_provenance(l: &Loaded, plan: &[PlannedRun]) -> Result<()> {
    let v = serde_json::json!({
        "experiment": l.exp,
        "spec": l.spec_path,
        "command": std::env::args().collect::<Vec<_>>().join(" "),
        "runs": plan.iter().map(|r| &r.id).collect::<Vec<_>>(),
        "aggregated_on": machine(),
        "aggregated_at": now_utc(),
    });
    std::fs::write(l.exp.results_dir.join("experiment.json"), serde_json::to_string_pretty(&v)?)?;
    // The small files of every run (never checkpoints), with the machine they ran on;
    // a run brought back from a record is recorded only where this results directory
    // lacks it (a runs directory shared with another spec, restored from that one's).
    for r in plan {
        let src = l.exp.run_dir(&r.id);
        let dst = l.exp.recorded_dir(&r.id);
        if !src.join("R.json").exists() || (src.join(experiment::RESTORED).exists() && dst.join("R.json").exists()) {
            continue;
        }
        std::fs::create_dir_all(&dst)?;
        experiment::write_updates(&src)?;
        for f in experiment::RECORD_FILES {
            if src.join(f).exists() {
                std::fs::copy(src.join(f), dst.join(f))?;
            }
        }
    }
    Ok(())
}

/// One run in this process (a child of the scheduler, or by hand).
/// With `--upgrade-configs`: rewrites a run's stored config when it lacks only
/// fields that now have defaults, i.e. when reading it with today's code gives
/// exactly the run's current config. Returns the fields added.
fn upgrade_config(dir: &Path, current: &continual::SequenceConfig) -> Result<Vec<String>> {
    let p = dir.join("config.json");
    if !p.exists() {
        return Ok(Vec::new());
    }
    let stored: serde_json::Value = serde_json::from_slice(&std::fs::read(&p)?)?;
    let now = serde_json::to_value(current)?;
    if stored == now {
        return Ok(Vec::new());
    }
    let Ok(read) = serde_json::from_value::<continual::SequenceConfig>(stored.clone()) else {
        return Ok(Vec::new());
    };
    if serde_json::to_value(&read)? != now {
        // Something the run was started with differs: not an upgrade.
        return Ok(Vec::new());
    }
    let added = rl::checkpoint::config_diff(&stored, &now);
    std::fs::write(dir.join("config.before-upgrade.json"), serde_json::to_string_pretty(&stored)?)?;
    std::fs::write(&p, serde_json::to_string_pretty(&now)?)?;
    Ok(added)
}

fn run_one(l: &Loaded, plan: &[PlannedRun], id: &str, upgrade: bool) -> Result<()> {
    let r = plan.iter().find(|r| r.id == id).ok_or_else(|| anyhow!("no run {id:?} in {}", l.spec_path.display()))?;
    let dir = l.exp.run_dir(id);
    let Some(_lock) = experiment::lock(&dir)? else {
        bail!("run {id} is already running (another process holds {})", dir.join("run.lock").display());
    };
    if let Some(after) = &r.after {
        if experiment::final_success(&l.exp.run_dir(after))?.is_none() {
            bail!("run {id} needs {after} to finish first");
        }
    }
    // Every invocation is recorded: a run resumed on another machine says so.
    let prov = dir.join("provenance.json");
    let mut history: Vec<serde_json::Value> =
        std::fs::read(&prov).ok().and_then(|b| serde_json::from_slice(&b).ok()).unwrap_or_default();
    let upgraded = if upgrade { upgrade_config(&dir, &r.config)? } else { Vec::new() };
    if !upgraded.is_empty() {
        eprintln!("{id}: config upgraded (fields added since the run started): {}", upgraded.join("; "));
    }
    history.push(serde_json::json!({
        "experiment": l.exp.name, "spec": l.spec_path, "run": id, "machine": machine(), "started": now_utc(),
        "config_upgraded": upgraded,
    }));
    std::fs::write(&prov, serde_json::to_string_pretty(&history)?)?;
    if experiment::progress(r, &dir)?.finished {
        // Idempotent for schedulers that start every run again (a resubmitted
        // Slurm array): nothing to run, once the stored config is the spec's
        // (the same check as a resume).
        continual::runner::check_stored_config(&r.config, &dir).with_context(|| format!("run {id}"))?;
        println!("{id}: already finished");
        return Ok(());
    }
    // A first task brought back from its record has no networks to start from.
    if let Some(after) = &r.after {
        let first = l.exp.run_dir(after);
        if first.join(experiment::RESTORED).exists() && !dir.join(experiment::STATE).exists() {
            bail!(
                "run {id} starts from {after}'s networks, but {after} was brought back from its record, which keeps \
                 none: remove {} and run again (it reruns {after})",
                first.display()
            );
        }
    }
    let mut opts = continual::RunOptions::new(&dir);
    // The reference run may run beside this one and have no results yet: the
    // run's own summary then has no R_single; the aggregation (which reads
    // both when they are done) is the authority either way.
    opts.reference = r.reference.as_ref().map(|x| l.exp.run_dir(x)).filter(|d| d.join("R.json").exists());
    let rep = continual::run_sequence(&r.config, l.tasks, &opts).with_context(|| format!("run {id}"))?;
    println!("{id}: {} of {} tasks, R = {:?}", rep.completed, rep.tasks.len(), rep.r);
    // A run the results directory already recorded (from another machine, or
    // before its checkpoints were lost) must have come out the same.
    match experiment::check_reproduction(&dir, &l.exp.recorded_dir(id))? {
        Some(true) => println!("{id}: reproduces its record bit for bit ({})", experiment::REPRODUCED),
        Some(false) => eprintln!(
            "{id}: DIFFERS from its record in {}: see {}",
            l.exp.results_dir.display(),
            dir.join(experiment::REPRODUCED).display()
        ),
        None => {}
    }
    Ok(())
}

/// The binary the runs use: a copy of this one under the runs directory, so
/// rebuilding the checkout never changes a running experiment.
fn pinned_binary(runs_dir: &Path) -> Result<PathBuf> {
    let exe = std::env::current_exe()?;
    let tag = env!("CRL_GIT_COMMIT");
    let dst = runs_dir.join("bin").join(format!("crl-{tag}-{}", std::fs::metadata(&exe)?.len()));
    if !dst.exists() {
        std::fs::create_dir_all(dst.parent().unwrap_or(runs_dir))?;
        let tmp = dst.with_extension("partial");
        std::fs::copy(&exe, &tmp)?;
        std::fs::rename(&tmp, &dst)?;
    }
    Ok(dst)
}

fn schedule(l: &Loaded, a: &ExperimentArgs, plan: &[PlannedRun], jobs: usize) -> Result<()> {
    std::fs::create_dir_all(&l.exp.runs_dir)?;
    let bin = pinned_binary(&l.exp.runs_dir)?;
    let mut running: Vec<(String, Child)> = Vec::new();
    let mut failed: BTreeSet<String> = BTreeSet::new();
    let mut done: BTreeSet<String> = BTreeSet::new();
    for r in plan {
        if experiment::progress(r, &l.exp.run_dir(&r.id))?.finished {
            done.insert(r.id.clone());
        }
    }
    eprintln!(
        "{}: {} runs, {} finished, {jobs} at a time, in {}",
        l.exp.name,
        plan.len(),
        done.len(),
        l.exp.runs_dir.display()
    );
    let order = start_order(plan);
    let mut last_report = Instant::now();
    // One bar for the whole experiment: env steps of every run, from their checkpoints.
    let total: u64 = plan.iter().map(|r| r.config.total_steps()).sum();
    let bar = crate::progress::steps(total, &l.exp.name);
    let mut last_bar: Option<Instant> = None;
    loop {
        if last_bar.is_none_or(|t| t.elapsed() > Duration::from_secs(5)) {
            last_bar = Some(Instant::now());
            let mut at = 0;
            for r in plan {
                at += experiment::progress(r, &l.exp.run_dir(&r.id)).map_or(0, |p| p.global_step);
            }
            bar.set_position(at);
            bar.set_message(format!("{} running, {}/{} runs done", running.len(), done.len(), plan.len()));
        }
        // Reap.
        let mut i = 0;
        while i < running.len() {
            if let Some(st) = running[i].1.try_wait()? {
                let (id, _) = running.remove(i);
                if st.success() {
                    crate::progress::line(&format!("{id}: finished"));
                    done.insert(id);
                } else {
                    crate::progress::line(&format!(
                        "{id}: failed ({st}); log: {}",
                        log_path(&l.exp.runs_dir, &id).display()
                    ));
                    failed.insert(id);
                }
            } else {
                i += 1;
            }
        }
        // Start what is ready, in `start_order`.
        let busy: BTreeSet<String> = running.iter().map(|(id, _)| id.clone()).collect();
        let mut ready: Vec<&PlannedRun> = plan
            .iter()
            .filter(|r| {
                !done.contains(&r.id)
                    && !failed.contains(&r.id)
                    && !busy.contains(&r.id)
                    && r.after.as_ref().is_none_or(|x| done.contains(x))
            })
            .collect();
        ready.sort_by_key(|r| order.get(&r.id).copied().unwrap_or(usize::MAX));
        let ready = ready.into_iter();
        // Runs of this experiment held by another invocation count against `jobs` too.
        let elsewhere = plan
            .iter()
            .filter(|r| {
                !done.contains(&r.id)
                    && !busy.contains(&r.id)
                    && experiment::is_locked(&l.exp.run_dir(&r.id)).unwrap_or(false)
            })
            .count();
        let mut started_any = false;
        for r in ready.take(jobs.saturating_sub(running.len() + elsewhere)) {
            let dir = l.exp.run_dir(&r.id);
            if experiment::is_locked(&dir)? {
                // Someone else runs it (another invocation): wait for it.
                continue;
            }
            let log = log_path(&l.exp.runs_dir, &r.id);
            std::fs::create_dir_all(log.parent().unwrap_or(&l.exp.runs_dir))?;
            let out = std::fs::OpenOptions::new().create(true).append(true).open(&log)?;
            let mut cmd = Command::new(&bin);
            cmd.arg("experiment").arg(&l.spec_path).arg("--run").arg(&r.id);
            cmd.arg("--runs-dir").arg(&l.exp.runs_dir);
            if a.upgrade_configs {
                cmd.arg("--upgrade-configs");
            }
            if let Some(d) = &a.results_dir {
                cmd.arg("--results-dir").arg(d);
            }
            cmd.stdin(Stdio::null()).stdout(out.try_clone()?).stderr(out);
            let child = cmd.spawn().with_context(|| format!("starting {}", bin.display()))?;
            crate::progress::line(&format!("{}: started (pid {}), log {}", r.id, child.id(), log.display()));
            running.push((r.id.clone(), child));
            started_any = true;
        }
        if running.is_empty() && !started_any {
            // Nothing of ours runs and nothing more can start: what is left is
            // failed, waits on a failed run, or is run by another invocation
            // (then wait for it and pick up what it finishes).
            let elsewhere = plan
                .iter()
                .any(|r| !done.contains(&r.id) && experiment::is_locked(&l.exp.run_dir(&r.id)).unwrap_or(false));
            if !elsewhere {
                break;
            }
            std::thread::sleep(Duration::from_secs(5));
            for r in plan {
                if experiment::progress(r, &l.exp.run_dir(&r.id))?.finished {
                    done.insert(r.id.clone());
                }
            }
            continue;
        }
        if last_report.elapsed() > Duration::from_secs(600) {
            last_report = Instant::now();
            crate::progress::suspend(|| print_status(l, plan, jobs))?;
        }
        std::thread::sleep(Duration::from_millis(500));
    }
    bar.finish_and_clear();
    if !failed.is_empty() {
        eprintln!("failed: {}", failed.iter().cloned().collect::<Vec<_>>().join(", "));
    }
    Ok(())
}

/// The order runs start in (position of each id): seed by seed; within a
/// seed, each first task of a study's pairs (the one most pairs wait on
/// first), then for each of its pairs the second task from scratch and the
/// pair itself, so an experiment cut short leaves whole pairs (both numbers
/// of their negative transfer) and its first tasks' networks are used while
/// they are on this machine; every other run after, in plan order.
fn start_order(plan: &[PlannedRun]) -> BTreeMap<String, usize> {
    let mut seeds: Vec<u64> = plan.iter().map(|r| r.config.seed).collect();
    seeds.dedup();
    let mut list: Vec<&str> = Vec::new();
    for &seed in &seeds {
        let of_seed: Vec<&PlannedRun> = plan.iter().filter(|r| r.config.seed == seed).collect();
        let pairs_of =
            |id: &str| of_seed.iter().filter(|r| r.after.as_deref() == Some(id)).copied().collect::<Vec<_>>();
        let mut firsts: Vec<&PlannedRun> = of_seed.iter().filter(|r| !pairs_of(&r.id).is_empty()).copied().collect();
        firsts.sort_by_key(|r| std::cmp::Reverse(pairs_of(&r.id).len()));
        for f in firsts {
            list.push(&f.id);
            for p in pairs_of(&f.id) {
                if let Some(scratch) = of_seed.iter().find(|x| x.after.is_none() && x.config.tasks == p.config.tasks) {
                    list.push(&scratch.id);
                }
                list.push(&p.id);
            }
        }
        list.extend(of_seed.iter().map(|r| r.id.as_str()));
    }
    let mut order = BTreeMap::new();
    for id in list {
        let n = order.len();
        order.entry(id.to_string()).or_insert(n);
    }
    order
}

fn log_path(runs_dir: &Path, id: &str) -> PathBuf {
    runs_dir.join(format!("{id}.log"))
}

#[derive(Debug, Args)]
pub struct StudyArgs {
    /// Online algorithm.
    #[arg(long, default_value = "ppo")]
    algo: String,
    /// Env steps per task.
    #[arg(long, default_value_t = 3_000_000)]
    budget: u64,
    /// Number of seeds (0..K).
    #[arg(long, default_value_t = 10)]
    seeds: u64,
    /// Only these of the paper's groups (rows, columns and top row; default: all 8).
    #[arg(long, value_delimiter = ',')]
    groups: Option<Vec<String>>,
    /// First-task groups (default: all 8).
    #[arg(long, value_delimiter = ',')]
    rows: Option<Vec<String>>,
    /// Second-task groups (default: all 8).
    #[arg(long, value_delimiter = ',')]
    cols: Option<Vec<String>>,
    /// Evaluate every this many env steps (default: every 10 PPO iterations / 1e5 SAC steps).
    #[arg(long)]
    eval_every: Option<u64>,
    /// Evaluation episodes.
    #[arg(long, default_value_t = 50)]
    eval_episodes: usize,
    /// Seed of the per-pair task draw.
    #[arg(long, default_value_t = 0)]
    pair_seed: u64,
    /// Runs at a time (default: the number of cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Only show the status.
    #[arg(long)]
    status: bool,
    /// Experiment name (runs and results directory).
    #[arg(long)]
    name: Option<String>,
    /// Where the spec is written (default: `<runs root>/<name>.yaml`).
    #[arg(long)]
    spec_out: Option<PathBuf>,
}

/// `crl study`: writes the spec of the official two-task design and runs it.
pub fn run_study(a: StudyArgs) -> Result<()> {
    let name = a.name.clone().unwrap_or_else(|| format!("two_task_{}_{}", a.algo, a.budget));
    let eval_every = a.eval_every.unwrap_or(if a.algo == "ppo" { 150_000 } else { 100_000 });
    let list = |v: &Option<Vec<String>>| v.as_ref().map(|x| format!("[{}]", x.join(", ")));
    let mut y = format!(
        "# Written by: {}\nname: {name}\nseeds: [{}]\noverrides:\n  steps_per_task: {}\n  eval_every_steps: {eval_every}\n  eval_episodes: {}\nstudy:\n  algo: {}\n  pair_seed: {}\n",
        std::env::args().collect::<Vec<_>>().join(" "),
        (0..a.seeds).map(|s| s.to_string()).collect::<Vec<_>>().join(", "),
        a.budget,
        a.eval_episodes,
        a.algo,
        a.pair_seed,
    );
    if let Some(g) = list(&a.groups) {
        y.push_str(&format!("  groups: {g}\n"));
    }
    if let Some(r) = list(&a.rows) {
        y.push_str(&format!("  rows: {r}\n"));
    }
    if let Some(c) = list(&a.cols) {
        y.push_str(&format!("  cols: {c}\n"));
    }
    let spec = a.spec_out.clone().unwrap_or_else(|| runs_root().join(format!("{name}.yaml")));
    std::fs::create_dir_all(spec.parent().unwrap_or(Path::new(".")))?;
    std::fs::write(&spec, y)?;
    eprintln!("spec: {}", spec.display());
    run(ExperimentArgs {
        spec,
        jobs: a.jobs,
        status: a.status,
        plan: false,
        aggregate: false,
        runs_dir: None,
        results_dir: None,
        rerun_recorded: false,
        upgrade_configs: false,
        emit: None,
        emit_dir: None,
        run: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(id: &str, task: &str, seed: u64, after: Option<&str>) -> PlannedRun {
        let mut c =
            continual::SequenceConfig::new(id, &[task], continual::Method::Finetune, continual::Algo::Ppo, 1000);
        c.seed = seed;
        let mut r = PlannedRun::new(id.to_string(), c);
        r.after = after.map(str::to_string);
        r
    }

    #[test]
    fn start_order_completes_pairs_seed_by_seed() {
        // Plan order as a study writes it: every scratch run, then the pairs.
        let plan = [
            run("s/a0", "a", 0, None),
            run("s/b0", "b", 0, None),
            run("s/c0", "c", 0, None),
            run("s/d0", "d", 0, None),
            run("p/a-b0", "b", 0, Some("s/a0")),
            run("p/c-a0", "a", 0, Some("s/c0")),
            run("p/c-b0", "b", 0, Some("s/c0")),
            run("s/a1", "a", 1, None),
            run("p/a-b1", "b", 1, Some("s/a1")),
        ];
        let o = start_order(&plan);
        let mut ids: Vec<&String> = o.keys().collect();
        ids.sort_by_key(|id| o[*id]);
        // c has the most pairs; its pairs' second tasks come with them; d,
        // which nothing needs, after every pair of seed 0; seed 1 last.
        assert_eq!(ids, ["s/c0", "s/a0", "p/c-a0", "s/b0", "p/c-b0", "p/a-b0", "s/d0", "s/a1", "p/a-b1"]);
        assert_eq!(o.len(), plan.len());
    }
}
