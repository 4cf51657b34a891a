# The paper's Easy sequence with ewc on SAC (paper's code: 3M steps per task).
name: easy_ewc_sac
set: easy
method: ewc
algo: sac
steps_per_task: 3000000
seed: 0
eval_episodes: 50
