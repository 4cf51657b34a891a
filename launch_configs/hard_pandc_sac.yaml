# The paper's Hard sequence with pandc on SAC (paper's code: 3M steps per task).
name: hard_pandc_sac
set: hard
method: pandc
algo: sac
steps_per_task: 3000000
seed: 0
eval_episodes: 50
