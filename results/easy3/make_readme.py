"""Writes results/easy3/README.md from the three runs' R.json / summary.json."""
import json, pathlib
root = pathlib.Path(__file__).parent
rows = []
out = ["# Easy sub-sequence, reduced budget: R&D vs fine-tuning vs ClonEx (SAC)", "",
       "Tasks (the paper's Easy sequence, in its order, 3 of 8): door-close, window-close, handle-press.",
       "Budget: 100k SAC env steps per task (paper: 3M), evaluation every 25k steps, 1 deterministic episode",
       "(fixed goal: resets are deterministic, so the paper's 50 episodes would be copies), seed 0.",
       "Commands (each run's `run.json` has the exact command and `config.json` the full config):", "",
       "```", "target/release/crl sequence launch_configs/easy3_rnd_sac.yaml --out results/easy3/rnd",
       "target/release/crl sequence launch_configs/easy3_finetune_sac.yaml --out results/easy3/finetune",
       "target/release/crl sequence launch_configs/easy3_clonex_sac.yaml --out results/easy3/clonex",
       "# NT for the baselines, R_single from R&D's from-scratch online learners:",
       "target/release/crl sequence launch_configs/easy3_finetune_sac.yaml --out results/easy3/finetune --reference results/easy3/rnd --summarize-only",
       "```", "", "| method | tasks done | avg success | NT | forgetting | FT |", "|---|---|---|---|---|---|"]
mats = []
for m in ["rnd", "finetune", "clonex"]:
    d = root / m
    if not (d / "summary.json").exists():
        continue
    s = json.loads((d / "summary.json").read_text())
    r = json.loads((d / "R.json").read_text())
    f = lambda v: "-" if v is None else f"{v:.3f}"
    su = s["summary"]
    out.append(f"| {m} | {s['completed']}/3 | {f(su['average_success'])} | {f(su['negative_transfer'])} | {f(su['forgetting'])} | {f(su['forward_transfer'])} |")
    mats.append((m, r))
out.append("")
for m, r in mats:
    out.append(f"**{m}**: R (row i = after learning task i), online learner's own success at the end of each task: {r['online_final']}")
    out.append("")
    out.append("| after \\ on | " + " | ".join(r["tasks"]) + " |")
    out.append("|---" * (len(r["tasks"]) + 1) + "|")
    for i, row in enumerate(r["R"]):
        out.append(f"| {r['tasks'][i]} | " + " | ".join(f"{v:.2f}" for v in row) + " |")
    out.append("")
    out.append(f"Plots: `{m}/success_curves.png` (deployable policy on every task over the sequence), `{m}/R.png`.")
    out.append("")
(root / "README.md").write_text("\n".join(out) + "\n" + (root / "NOTES.md").read_text() if (root / "NOTES.md").exists() else "\n".join(out) + "\n")
print((root / "README.md").read_text())
