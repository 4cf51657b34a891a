"""Reading PPO and SAC runs of `crl experiment` (shared by the diagnostics scripts here).

A run directory holds `metrics.jsonl` (one line per episode and one per PPO iteration of
15k env steps or per 500 SAC updates) where it ran; its committed record (`results/<experiment>/runs/<id>/`)
keeps at most 400 of the iteration lines, evenly spaced, as `updates.jsonl`. `probe` runs `crl env probe` (the
binary `$CRL` or target/release/crl) on a run's final `policy.safetensors`.
"""
import csv
import functools
import json
import os
import pathlib
import subprocess

ROOT = pathlib.Path(__file__).resolve().parents[2]
CRL = os.environ.get("CRL", str(ROOT / "target/release/crl"))
NAN = float("nan")


@functools.lru_cache(maxsize=None)
def probe(run, task, seed, head=0, episodes=5):
    """`crl env probe` of the run's final policy on `task` with `head` (None without the binary)."""
    if not pathlib.Path(CRL).exists():
        return None
    out = subprocess.run(
        [CRL, "env", "probe", "--weights", str(run / "policy.safetensors"), "--task", task,
         "--seed", str(seed), "--episodes", str(episodes), "--head", str(head)],
        check=True, capture_output=True, text=True).stdout
    return json.loads(out)


@functools.lru_cache(maxsize=None)
def metric_rows(run):
    """The run's metrics where it ran, else the updates its record keeps, else none (read once)."""
    src = next((run / f for f in ("metrics.jsonl", "updates.jsonl") if (run / f).exists()), None)
    return [json.loads(l) for l in open(src)] if src else []


@functools.lru_cache(maxsize=None)
def iterations(run):
    """The PPO iteration lines (losses, log std) of a run."""
    return [r for r in metric_rows(run) if "losses/entropy" in r]


@functools.lru_cache(maxsize=None)
def sac_updates(run):
    """The SAC update lines (one per 500 updates: losses, alpha, log pi, Q values) of a run."""
    return [r for r in metric_rows(run) if "losses/alpha" in r]


@functools.lru_cache(maxsize=None)
def episodes(run):
    """The training episode lines (return, success of the sampled-action episode) of a run."""
    return [r for r in metric_rows(run) if "charts/episodic_return" in r]


def mean(xs):
    """Mean of the known values (NaN: not recorded)."""
    xs = [x for x in xs if x == x]
    return sum(xs) / len(xs) if xs else NAN


def write_csv(rows, out):
    """Rows of dicts as CSV, floats to 3 decimals, NaN as empty."""
    with open(out, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0].keys()))
        w.writeheader()
        for r in rows:
            w.writerow({k: (("" if v != v else f"{v:.3f}") if isinstance(v, float) else v) for k, v in r.items()})


def read_csv_by_run(path):
    """What `write_csv` wrote, back as rows grouped by their `run` (numbers as numbers,
    empty as NaN); {} where there is no file yet."""
    def typed(v):
        if v == "":
            return NAN
        for t in (int, float):
            try:
                return t(v)
            except ValueError:
                pass
        return v
    by_run = {}
    if pathlib.Path(path).exists():
        with open(path, newline="") as fh:
            for r in csv.DictReader(fh):
                by_run.setdefault(r["run"], []).append({k: typed(v) for k, v in r.items()})
    return by_run
