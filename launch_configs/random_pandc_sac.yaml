# The paper's Random sequence with pandc on SAC (paper's code: 3M steps per task).
name: random_pandc_sac
set: random
method: pandc
algo: sac
steps_per_task: 3000000
seed: 0
eval_episodes: 50
