# The paper's Random sequence with finetune on SAC (paper's code: 3M steps per task).
name: random_finetune_sac
set: random
method: finetune
algo: sac
steps_per_task: 3000000
seed: 0
eval_episodes: 50
