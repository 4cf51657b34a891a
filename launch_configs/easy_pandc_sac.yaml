# The paper's Easy sequence with pandc on SAC (paper's code: 3M steps per task).
name: easy_pandc_sac
set: easy
method: pandc
algo: sac
steps_per_task: 3000000
seed: 0
eval_episodes: 50
