# Reduced-budget Easy sub-sequence (issue 5's recorded experiment): three tasks of
# the paper's Easy sequence in its order, 100k SAC steps per task (paper: 3M),
# evaluated every 25k steps. One evaluation episode: with the fixed goal the
# resets are deterministic, so the paper's 50 deterministic episodes are copies.
name: easy3_clonex_sac
tasks: [door-close, window-close, handle-press]
method: clonex
algo: sac
steps_per_task: 100000
seed: 0
eval_every_steps: 25000
eval_episodes: 1
distill:
  data_size: 100000
