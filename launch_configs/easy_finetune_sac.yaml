# The paper's Easy sequence with finetune on SAC (paper's code: 3M steps per task).
name: easy_finetune_sac
set: easy
method: finetune
algo: sac
steps_per_task: 3000000
seed: 0
eval_episodes: 50
