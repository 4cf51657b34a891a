# Partial resets at the switch, on the two pairs of the Figure 2 slice
# (fig2_ppo_slice.yaml) that never learned their second task on either of its
# seeds (0, 1) while PPO from scratch learns it: button-press ->
# handle-press-side and button-press-wall -> plate-slide-side. Each second
# task runs again from the first task's final networks with one part at its
# fresh initialisation: the actor (policy mean network and log std), the
# critic (value function), or only PPO's learned log std (does the narrow
# inherited exploration explain the failure?). Seeds 2 and 3 are new: the
# pairs were picked on seeds 0-1, so seeds 2-3 test, out of sample, whether
# their negative transfer holds at all. Same budget and evaluation as the
# slice; it shares the slice's runs directory, so for seeds 0-1 the first
# tasks, the from-scratch runs and the fine-tuned pairs are the slice's own
# (skipped as finished). 12 runs per seed (6 for seeds 0-1).
# The paper's Remark 2 / ablation: partial initialisation does not fully
# address negative transfer.
name: fig2_partial_reset
runs_dir: fig2_ppo_slice
results_dir: results/fig2_partial_reset
seeds: [0, 1, 2, 3]
overrides:
  steps_per_task: 1000000
  eval_every_steps: 150000
  eval_episodes: 50
study:
  algo: ppo
  pairs: [[button-press, handle-press-side], [button-press-wall, plate-slide-side]]
  pair_seed: 0
  resets: [[actor], [critic], [log_std]]
