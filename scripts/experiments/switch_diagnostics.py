#!/usr/bin/env python3
"""What the PPO learner looks like at and after the task switch of a two-task study.

For every finished pair of a two-task study (crl experiment, `pair/<first>--<second>_s<seed>`)
and the same second task from scratch (`scratch/<second>_s<seed>`), reads each run's
`metrics.jsonl` (one line per PPO iteration of 15k env steps; in a committed record,
`results/<experiment>/runs/`, its `updates.jsonl`, without episode returns) and
`eval.jsonl`, and writes
one row per pair: the first task's final policy log-std (what the pair starts from), the
pair's and the from-scratch run's mean log-std, entropy, value loss and episodic return
over the first iterations and at the end, and both evaluation curves. The runs' metrics
stay in the runs directory (not committed); this table is the small result.

It also probes the first task's final policy on the second task (`crl env probe`, the
binary `$CRL` or target/release/crl: the inherited policy before any training on the new
task): return of its deterministic episode and of 5 sampled ones, and the share of states
(of those sampled episodes) where its mean action sits at a bound of [-1, 1] (saturated),
averaged over the 4 action dimensions.

A pair run with a partial reset (`pair/<first>--<second>+reset-<parts>_s<seed>`, a study's
`resets`) is a row of its own, its parts in the `reset` column. Optional further arguments
keep only the pairs named `<first>--<second>`; `--seeds 0,1` keeps those seeds, `--no-resets`
leaves the partial-reset runs out.

  scripts/experiments/switch_diagnostics.py ~/.cache/crl/runs/fig2_ppo_slice \
      results/fig2_ppo_slice/switch_diagnostics.csv --seeds 0,1 --no-resets
  scripts/experiments/switch_diagnostics.py ~/.cache/crl/runs/fig2_ppo_slice \
      results/fig2_partial_reset/switch_diagnostics.csv \
      button-press--handle-press-side button-press-wall--plate-slide-side
"""
import argparse
import json
import pathlib

from run_records import NAN, iterations, mean, metric_rows, probe, write_csv


def episodes(run, first_steps):
    # A record keeps no episodes: NaN there.
    rets = [r["charts/episodic_return"] for r in metric_rows(run) if "charts/episodic_return" in r and r["global_step"] <= first_steps]
    return sum(rets) / len(rets) if rets else float("nan")


def curve(run):
    return [json.loads(l)["success"][0] for l in open(run / "eval.jsonl")]


def outcome(pair, scratch):
    solved_pair = [i for i, s in enumerate(pair) if s > 0]
    solved_scratch = [i for i, s in enumerate(scratch) if s > 0]
    if not solved_scratch:
        return "scratch never solves"
    if not solved_pair:
        return "never learned"
    if solved_pair[0] > solved_scratch[0]:
        return "later"
    if solved_pair[0] < solved_scratch[0]:
        return "earlier"
    return "same"


def main(runs_dir, out, only=(), seeds=None, resets=True):
    runs_dir = pathlib.Path(runs_dir).expanduser()
    head = 10  # PPO iterations = the first 150k env steps
    rows = []
    for pair in sorted((runs_dir / "pair").glob("*_s[0-9]*")):
        if not pair.is_dir() or not (pair / "summary.json").exists():
            continue
        name, seed = pair.name.rsplit("_s", 1)
        first, rest = name.split("--")
        second, _, reset = rest.partition("+reset-")
        if (only and f"{first}--{second}" not in only) or (seeds is not None and seed not in seeds) \
                or (reset and not resets):
            continue
        scratch = runs_dir / "scratch" / f"{second}_s{seed}"
        first_run = runs_dir / "scratch" / f"{first}_s{seed}"
        if not all((r / "summary.json").exists() for r in (pair, scratch, first_run)):
            continue
        # A run recorded before records kept its updates has none: its columns are empty.
        p, s, f = iterations(pair), iterations(scratch), iterations(first_run)
        if not p:
            continue
        cp, cs = curve(pair), curve(scratch)
        row = {
            "pair": f"{first} -> {second}",
            "seed": seed,
            "reset": reset.replace("-", "+"),
            "outcome": outcome(cp, cs),
            "first_final_log_std": f[-1]["charts/mean_log_std"] if f else NAN,
        }
        pr = probe(first_run, second, seed)
        row["inherited_det_return"] = pr["deterministic_return"] if pr else NAN
        row["inherited_sampled_return"] = pr["sampled_return"] if pr else NAN
        row["inherited_mean_at_bound"] = mean(pr["mean_at_bound"]) if pr else NAN
        row["inherited_sampled_at_bound"] = mean(pr["sampled_at_bound"]) if pr else NAN
        for tag, it, run in (("pair", p, pair), ("scratch", s, scratch)):
            if not it:
                for k in ("log_std_it1", "log_std_150k", "log_std_end", "entropy_150k", "value_loss_it1", "return_150k"):
                    row[f"{tag}_{k}"] = NAN
                row[f"{tag}_curve"] = " ".join(f"{x:g}" for x in curve(run))
                continue
            row[f"{tag}_log_std_it1"] = it[0]["charts/mean_log_std"]
            row[f"{tag}_log_std_150k"] = it[head - 1]["charts/mean_log_std"]
            row[f"{tag}_log_std_end"] = it[-1]["charts/mean_log_std"]
            row[f"{tag}_entropy_150k"] = mean([r["losses/entropy"] for r in it[:head]])
            row[f"{tag}_value_loss_it1"] = it[0]["losses/value_loss"]
            row[f"{tag}_return_150k"] = episodes(run, head * 15000)
            row[f"{tag}_curve"] = " ".join(f"{x:g}" for x in (cp if tag == "pair" else cs))
        rows.append(row)
    write_csv(rows, out)
    by = {}
    for r in rows:
        by.setdefault((r["reset"] or "none", r["outcome"]), []).append(r)
    print(f"{len(rows)} pairs -> {out}")
    cols = ["first_final_log_std", "inherited_det_return", "inherited_sampled_return", "inherited_mean_at_bound",
            "inherited_sampled_at_bound", "pair_log_std_it1", "scratch_log_std_it1", "pair_log_std_150k",
            "scratch_log_std_150k", "pair_entropy_150k", "scratch_entropy_150k", "pair_value_loss_it1",
            "scratch_value_loss_it1", "pair_return_150k", "scratch_return_150k"]
    print("| reset | outcome | n | " + " | ".join(cols) + " |")
    print("|---|---|---|" + "---|" * len(cols))
    for (reset, k), rs in sorted(by.items()):
        print(f"| {reset} | {k} | {len(rs)} | " + " | ".join(f"{mean([r[c] for r in rs]):.2f}" for c in cols) + " |")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs_dir")
    ap.add_argument("out")
    ap.add_argument("pairs", nargs="*", help="keep only these <first>--<second> pairs")
    ap.add_argument("--seeds", help="keep only these seeds, e.g. 0,1")
    ap.add_argument("--no-resets", action="store_true", help="leave the partial-reset runs out")
    a = ap.parse_args()
    main(a.runs_dir, a.out, set(a.pairs), set(a.seeds.split(",")) if a.seeds else None, not a.no_resets)
