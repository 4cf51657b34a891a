# Figure 1 of the paper (PPO): sweep-into -> push-wall -> window-close with
# finetune, the paper's PPO budget (3M env steps per task). Evaluation every
# 150k env steps = every 10 PPO iterations (the official vpg.py), 50
# deterministic episodes on every task (a repeated episode is played once).
# R&D's online learners are reset per task, so its runs also give each
# task's from-scratch curve (R_single).
name: fig1_finetune_ppo
tasks: [sweep-into, push-wall, window-close]
method: finetune
algo: ppo
steps_per_task: 3000000
seed: 0
eval_every_steps: 150000
eval_episodes: 50
