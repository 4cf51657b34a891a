# The paper's Random sequence with rnd on SAC (paper's code: 3M steps per task).
name: random_rnd_sac
set: random
method: rnd
algo: sac
steps_per_task: 3000000
seed: 0
eval_episodes: 50
