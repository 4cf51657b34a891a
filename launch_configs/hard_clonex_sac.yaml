# The paper's Hard sequence with clonex on SAC (paper's code: 3M steps per task).
name: hard_clonex_sac
set: hard
method: clonex
algo: sac
steps_per_task: 3000000
seed: 0
eval_episodes: 50
