#!/usr/bin/env python3
"""What each task of a sequence run looks like to its learner: update sizes, entropy,
Q-value scale and saturation.

For every finished run (all its tasks done) of a sequence experiment (`crl experiment`, `<runs_dir>/<id>/`),
one row per task. PPO: the iterations on it, how many had an approximate KL between the
policy that collected the data and the updated one above 1 (a step of PPO's clipped
objective normally stays near 0.01; above 1 the update left the trust region far
behind), the largest and the first such KL, the mean log std at the task's first and last
iteration. SAC: its update lines (one per 500 updates), the temperature alpha, log pi of
sampled actions (minus the entropy) and critic 1's mean Q value at the task's first and
last line and the largest Q value, and the success share of its training (sampled-action)
episodes per fifth of the task. Both: the online learner's success at each evaluation of
the task, and a probe (`crl env probe`, 5 sampled episodes) of the run's final policy on
the task with the task's head: the share of states where its mean action sits at a bound
of [-1, 1] and its mean |Gaussian mean| before the clip or tanh, averaged over the 4
action dimensions. The final policy is the deployable one (R&D: the distilled offline
actor; otherwise the online learner after the last task), so for every task but the
last it is the network as later tasks left it.

Optional further arguments probe only those run ids; the other runs' rows already at OUT
stay. A run brought back from its committed record on another machine (`restored` in
`crl experiment --status`) has no final policy here: its rows are kept from the CSV
already at OUT when it has them (they were probed where the run's policy was), else
written with the probe columns empty; rows at OUT of runs with no directory here at all
stay as they are.

  scripts/experiments/sequence_diagnostics.py ~/.cache/crl/runs/table1_hard_ppo \
      results/table1_hard_ppo/sequence_diagnostics.csv
  scripts/experiments/sequence_diagnostics.py ~/.cache/crl/runs/fig1_sac \
      results/fig1_sac/sequence_diagnostics.csv
"""
import argparse
import json
import pathlib

from run_records import NAN, episodes, iterations, mean, probe, read_csv_by_run, sac_updates, write_csv

KL_BIG = 1.0


def ppo_learner(run, i):
    """PPO on task i: its iterations, the KL of its updates, its log std at both ends."""
    it = [r for r in iterations(run) if r["task_index"] == i]
    kl = [r["losses/approx_kl"] for r in it]
    return {
        "iterations": len(it),
        "kl_above_1": sum(k > KL_BIG for k in kl),
        "kl_max": max(kl) if kl else NAN,
        "kl_first": kl[0] if kl else NAN,
        "log_std_first": it[0]["charts/mean_log_std"] if it else NAN,
        "log_std_last": it[-1]["charts/mean_log_std"] if it else NAN,
    }


def sac_learner(run, i):
    """SAC on task i: its update lines (per 500 updates), the temperature, log pi (minus the
    entropy) and Q-value scale at its first and last line, and the success share of its
    sampled-action training episodes per fifth of the task."""
    up = [r for r in sac_updates(run) if r["task_index"] == i]
    eps = [r["charts/success"] for r in episodes(run) if r["task_index"] == i]
    fifths = [eps[k * len(eps) // 5:(k + 1) * len(eps) // 5] for k in range(5)] if len(eps) >= 5 else []
    ends = lambda key: (up[0][key], up[-1][key]) if up else (NAN, NAN)
    (a0, a1), (l0, l1), (q0, q1) = ends("losses/alpha"), ends("losses/log_pi"), ends("losses/qf1_values")
    return {
        "update_lines": len(up),
        "alpha_first": a0, "alpha_last": a1,
        "log_pi_first": l0, "log_pi_last": l1,
        "q_first": q0, "q_last": q1,
        "q_max": max(r["losses/qf1_values"] for r in up) if up else NAN,
        "train_success_fifths": " ".join(f"{mean(f):.2f}" for f in fifths),
    }


def main(runs_dir, out, only=()):
    runs_dir = pathlib.Path(runs_dir).expanduser()
    earlier = read_csv_by_run(out)
    rows = []
    for run in sorted(p for p in runs_dir.iterdir() if p.is_dir() and (p / "summary.json").exists()):
        if only and run.name not in only:
            rows += earlier.get(run.name, [])
            continue  # not asked for: its rows already at OUT stay as they are
        cfg = json.load(open(run / "config.json"))
        if json.load(open(run / "summary.json")).get("completed") != len(cfg["tasks"]):
            continue  # still running: its final policy is not the run's
        has_policy = (run / "policy.safetensors").exists()
        if not has_policy and run.name in earlier:
            rows += earlier[run.name]
            continue  # restored from its record: probed where its policy was
        evals = [json.loads(l) for l in open(run / "eval.jsonl")]
        for i, task in enumerate(cfg["tasks"]):
            head = 0 if cfg["shared_head"] else i
            pr = probe(run, task, cfg["seed"], head) if has_policy else None
            row = {"run": run.name, "method": cfg["method"], "seed": cfg["seed"], "task_index": i, "task": task}
            row.update(sac_learner(run, i) if cfg["algo"] == "sac" else ppo_learner(run, i))
            row.update({
                "online_curve": " ".join(f"{e['online']:g}" for e in evals if e.get("task_index") == i and "online" in e),
                "final_mean_at_bound": mean(pr["mean_at_bound"]) if pr else NAN,
                "final_mean_abs_pre_clip": mean(pr["mean_abs_pre_squash"]) if pr else NAN,
                "final_det_success": float(pr["deterministic_success"]) if pr else NAN,
            })
            rows.append(row)
    here = {p.name for p in runs_dir.iterdir() if p.is_dir()}
    for name in sorted(set(earlier) - here):
        rows += earlier[name]  # its run directory is not here (another machine's): its rows stay
    if not rows:
        print(f"no finished run in {runs_dir} and no rows at {out}: nothing written")
        return
    write_csv(rows, out)
    print(f"{len(rows)} rows -> {out}")
    learner = (["update_lines", "alpha_last", "log_pi_first", "log_pi_last", "q_first", "q_last"] if "alpha_first" in rows[0]
               else ["iterations", "kl_above_1", "kl_max"])
    cols = learner + ["final_mean_at_bound", "final_mean_abs_pre_clip", "final_det_success"]
    print("| method | tasks | " + " | ".join(cols) + " |")
    print("|---|---|" + "---|" * len(cols))
    for method in sorted({r["method"] for r in rows}):
        for part, sel in (("first", lambda r: r["task_index"] == 0), ("later", lambda r: r["task_index"] > 0)):
            rs = [r for r in rows if r["method"] == method and sel(r)]
            if rs:
                agg = [sum(r[c] for r in rs) if c in ("iterations", "kl_above_1", "update_lines") else mean([r[c] for r in rs]) for c in cols]
                print(f"| {method} | {part} ({len(rs)}) | " + " | ".join(f"{v:.2f}" if isinstance(v, float) else str(v) for v in agg) + " |")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs_dir")
    ap.add_argument("out")
    ap.add_argument("runs", nargs="*", help="probe only these run ids (the other runs' rows at OUT stay)")
    a = ap.parse_args()
    main(a.runs_dir, a.out, set(a.runs))
