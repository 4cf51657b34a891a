# Partial resets at the switch, on the two pairs of the Figure 2 slice
# (fig2_ppo_slice.yaml) that never learned their second task on either seed
# while PPO from scratch learns it: button-press -> handle-press-side and
# button-press-wall -> plate-slide-side (the Button row, Handle and Plate
# columns). Each second task runs again from the first task's final networks
# with one part at its fresh initialisation: the actor (policy mean network
# and log std), the critic (value function), or only PPO's learned log std
# (does the narrow inherited exploration explain the failure?). Same budget,
# seeds and evaluation as the slice; it shares the slice's runs directory, so
# the first tasks, the from-scratch runs and the fine-tuned pairs are the
# slice's own (skipped as finished) and only the 12 reset runs are new.
# The paper's Remark 2 / ablation: partial initialisation does not fully
# address negative transfer.
name: fig2_partial_reset
runs_dir: fig2_ppo_slice
results_dir: results/fig2_partial_reset
seeds: [0, 1]
overrides:
  steps_per_task: 1000000
  eval_every_steps: 150000
  eval_episodes: 50
study:
  algo: ppo
  rows: [button]
  cols: [handle, plate]
  diagonal: false
  pair_seed: 0
  resets: [[actor], [critic], [log_std]]
