# The paper's Random sequence with finetune on PPO (Table 1's PPO column; 3M steps per task).
name: random_finetune_ppo
set: random
method: finetune
algo: ppo
steps_per_task: 3000000
eval_every_steps: 150000  # every 10 PPO iterations, as the official vpg.py:450
seed: 0
eval_episodes: 50
