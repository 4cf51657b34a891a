# The paper's Random sequence with clonex on SAC (paper's code: 3M steps per task).
name: random_clonex_sac
set: random
method: clonex
algo: sac
steps_per_task: 3000000
seed: 0
eval_episodes: 50
