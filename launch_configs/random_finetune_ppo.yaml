# The paper's Random sequence with finetune on PPO (Table 1's PPO column; 3M steps per task).
name: random_finetune_ppo
set: random
method: finetune
algo: ppo
steps_per_task: 3000000
seed: 0
eval_episodes: 50
