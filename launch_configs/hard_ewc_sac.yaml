# The paper's Hard sequence with ewc on SAC (paper's code: 3M steps per task).
name: hard_ewc_sac
set: hard
method: ewc
algo: sac
steps_per_task: 3000000
seed: 0
eval_episodes: 50
