# A slice of the paper's Figure 2 (the two-task study) with PPO, in the
# official design (crates/continual/src/study.rs): the from-scratch top row
# (all 24 tasks of the 8 groups), the rows the paper singles out (Button and
# Sweep as first task, every second group) and the diagonal (same-group
# pairs), seeds 0-1, at a REDUCED budget of 1M env steps per task (the paper:
# 3M) to fit the compute: 92 one-task runs, ~26 core-hours at ~1k env steps/s.
name: fig2_ppo_slice
runs_dir: fig2_ppo_slice
results_dir: results/fig2_ppo_slice
seeds: [0, 1]
overrides:
  steps_per_task: 1000000
  eval_every_steps: 150000
  eval_episodes: 50
study:
  algo: ppo
  rows: [button, sweep]
  diagonal: true
  pair_seed: 0
