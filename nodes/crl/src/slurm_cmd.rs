//! `crl experiment FILE --emit slurm`: the experiment as Slurm array jobs, for
//! a cluster (or a workstation) that runs Slurm.
//!
//! Writes into `<runs_dir>/slurm/` (or `--emit-dir`):
//! - `stage-K.runs`: the run ids of stage K, one per line. A run that needs
//!   another to finish first (`after`, e.g. a two-task pair after its
//!   from-scratch run) is one stage later than it.
//! - `run.sbatch`: one array task = one run, `crl experiment FILE --run ID`
//!   with the same runs directory as a local `crl experiment`, so the two are
//!   interchangeable: a run finished by either is skipped by both, a stopped
//!   one resumes from its checkpoint under either.
//! - `aggregate.sbatch`: `crl experiment FILE --aggregate` after the last stage.
//! - `submit.sh [SBATCH ARGS...]`: submits the stages (each `afterok` the one
//!   before) and the aggregation (`afterany` the last). Idempotent: run it
//!   again after any interruption.
//!
//! The binary is the pinned copy under the runs directory (as the local
//! scheduler uses); the runs directory must be on a file system every node of
//! the cluster mounts at the same path.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, bail, Context, Result};

use continual::experiment::PlannedRun;

/// The stages of a plan: runs without `after` first, each other run one stage
/// after the run it waits for. Ids keep the plan's order within a stage.
pub fn stages<'a>(runs: impl IntoIterator<Item = (&'a str, Option<&'a str>)>) -> Result<Vec<Vec<String>>> {
    let runs: Vec<(&str, Option<&str>)> = runs.into_iter().collect();
    let after: BTreeMap<&str, Option<&str>> = runs.iter().copied().collect();
    if after.len() != runs.len() {
        bail!("the plan names a run twice");
    }
    let mut level: BTreeMap<&str, usize> = BTreeMap::new();
    for &(id, _) in &runs {
        // Walk up the `after` chain (no longer than the plan, or it is a cycle).
        let (mut depth, mut cur) = (0usize, id);
        while let Some(prev) = after.get(cur).copied().flatten() {
            if !after.contains_key(prev) {
                bail!("run {cur} waits for {prev}, which is not in the plan");
            }
            depth += 1;
            if depth > runs.len() {
                bail!("runs wait for each other in a cycle (through {id})");
            }
            cur = prev;
        }
        level.insert(id, depth);
    }
    let n = level.values().max().map_or(0, |m| m + 1);
    let mut out = vec![Vec::new(); n];
    for &(id, _) in &runs {
        out[level[id]].push(id.to_string());
    }
    Ok(out)
}

/// `'...'` for a POSIX shell.
fn sh_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

fn path_str(p: &Path) -> Result<String> {
    p.to_str().map(str::to_string).ok_or_else(|| anyhow!("{}: not UTF-8, cannot go into a job script", p.display()))
}

/// What [`emit`] wrote.
#[derive(Debug)]
pub struct Emitted {
    pub dir: PathBuf,
    pub stages: Vec<Vec<String>>,
}

/// Everything a job needs to run one run or the aggregation, absolute.
pub struct JobPaths<'a> {
    pub name: &'a str,
    pub spec: &'a Path,
    pub runs_dir: &'a Path,
    pub results_dir: &'a Path,
    pub bin: &'a Path,
}

/// Writes the job scripts for `plan` into `dir`. `max_parallel` caps the
/// array tasks running at once (Slurm's `--array=...%N`).
pub fn emit(
    p: &JobPaths,
    plan: &[PlannedRun],
    dir: &Path,
    max_parallel: Option<usize>,
    upgrade_configs: bool,
) -> Result<Emitted> {
    let stages = stages(plan.iter().map(|r| (r.id.as_str(), r.after.as_deref())))?;
    if stages.is_empty() {
        bail!("the experiment has no runs");
    }
    let dir = std::path::absolute(dir)?;
    std::fs::create_dir_all(dir.join("logs")).with_context(|| format!("creating {}", dir.display()))?;
    let cwd = std::env::current_dir()?;
    let q = |x: &Path| path_str(x).map(|s| sh_quote(&s));
    let (bin, spec, runs, results) = (q(p.bin)?, q(p.spec)?, q(p.runs_dir)?, q(p.results_dir)?);
    // #SBATCH lines are not shell: no quoting there.
    let directive_path = |x: &Path| -> Result<String> {
        let s = path_str(x)?;
        if s.contains(char::is_whitespace) {
            bail!("{s}: a path in an #SBATCH line cannot have spaces (use --emit-dir, or run from another folder)");
        }
        Ok(s)
    };
    let logs = directive_path(&dir.join("logs"))?;
    let cwd = directive_path(&cwd)?;
    let header = format!(
        "# Written by `crl experiment --emit slurm` (commit {}) for experiment {}.\n",
        env!("CRL_GIT_COMMIT"),
        p.name
    );
    let upgrade = if upgrade_configs { " --upgrade-configs" } else { "" };
    let run_sbatch = format!(
        "#!/bin/bash\n{header}# One array task = one run: line SLURM_ARRAY_TASK_ID + 1 of the stage file given as $1.\n\
         #SBATCH --job-name=crl-{name}\n#SBATCH --cpus-per-task=1\n#SBATCH --output={logs}/%x-%A_%a.out\n\
         #SBATCH --chdir={cwd}\nset -euo pipefail\nlist=$1\n\
         id=$(sed -n \"$((SLURM_ARRAY_TASK_ID + 1))p\" \"$list\")\n\
         [ -n \"$id\" ] || {{ echo \"no run for array task $SLURM_ARRAY_TASK_ID in $list\" >&2; exit 2; }}\n\
         echo \"run $id (array job $SLURM_ARRAY_JOB_ID task $SLURM_ARRAY_TASK_ID) on $(hostname)\"\n\
         exec {bin} experiment {spec} --run \"$id\" --runs-dir {runs} --results-dir {results}{upgrade}\n",
        name = p.name,
    );
    let aggregate_sbatch = format!(
        "#!/bin/bash\n{header}# Aggregates what has finished (after the last stage, whatever its outcome).\n\
         #SBATCH --job-name=crl-{name}-aggregate\n#SBATCH --cpus-per-task=1\n#SBATCH --output={logs}/%x-%j.out\n\
         #SBATCH --chdir={cwd}\nset -euo pipefail\n\
         exec {bin} experiment {spec} --aggregate --runs-dir {runs} --results-dir {results}\n",
        name = p.name,
    );
    let limit = max_parallel.map(|m| format!("%{}", m.max(1))).unwrap_or_default();
    let mut submit = format!(
        "#!/bin/bash\n{header}# Submits the experiment's {} runs in {} stage(s) (a stage starts when every run of the\n\
         # stage before has succeeded), then its aggregation into {}.\n\
         # Arguments go to every sbatch call, e.g. --partition=cpu --account=me --time=24:00:00.\n\
         # Idempotent: run it again after any interruption; finished runs end at once, stopped\n\
         # ones resume from their checkpoints.\n\
         set -euo pipefail\nhere=$(cd \"$(dirname \"$0\")\" && pwd)\ndep=()\n",
        plan.len(),
        stages.len(),
        path_str(p.results_dir)?,
    );
    for (k, ids) in stages.iter().enumerate() {
        let file = format!("stage-{k}.runs");
        std::fs::write(dir.join(&file), ids.iter().map(|i| format!("{i}\n")).collect::<String>())?;
        submit.push_str(&format!(
            "j=$(sbatch --parsable \"$@\" --array=0-{}{limit} \"${{dep[@]}}\" \"$here/run.sbatch\" \"$here/{file}\")\n\
             j=${{j%%;*}}\necho \"stage {k}: array job $j ({} runs)\"\ndep=(--dependency=afterok:$j)\n",
            ids.len() - 1,
            ids.len(),
        ));
    }
    submit.push_str(
        "a=$(sbatch --parsable \"$@\" --dependency=afterany:$j \"$here/aggregate.sbatch\")\n\
         echo \"aggregate: job ${a%%;*}\"\n",
    );
    for (name, text) in [("run.sbatch", &run_sbatch), ("aggregate.sbatch", &aggregate_sbatch), ("submit.sh", &submit)] {
        let f = dir.join(name);
        std::fs::write(&f, text).with_context(|| format!("writing {}", f.display()))?;
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&f, std::fs::Permissions::from_mode(0o755))?;
    }
    Ok(Emitted { dir, stages })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stages_follow_after_and_keep_plan_order() {
        let plan = [
            ("scratch/a", None),
            ("pair/a-b", Some("scratch/a")),
            ("scratch/b", None),
            ("pair/b-a", Some("scratch/b")),
            ("third", Some("pair/a-b")),
        ];
        let s = stages(plan).unwrap();
        assert_eq!(s, vec![vec!["scratch/a", "scratch/b"], vec!["pair/a-b", "pair/b-a"], vec!["third"]]);
        assert_eq!(stages([("x", None), ("y", None)]).unwrap(), vec![vec!["x", "y"]]);
        let e = stages([("x", Some("nope"))]).unwrap_err().to_string();
        assert!(e.contains("not in the plan"), "{e}");
        let e = stages([("x", Some("y")), ("y", Some("x"))]).unwrap_err().to_string();
        assert!(e.contains("cycle"), "{e}");
        assert!(stages([("x", None), ("x", None)]).is_err());
    }

    #[test]
    fn shell_quoting_survives_quotes() {
        assert_eq!(sh_quote("a b"), "'a b'");
        assert_eq!(sh_quote("it's"), r"'it'\''s'");
    }
}
