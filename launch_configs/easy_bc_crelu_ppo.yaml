# ClonEx (BC, the paper's PPO ClonEx) + CReLU on the Easy sequence (the paper's Table 1 baseline, PPO column; 3M steps per task).
name: easy_bc_crelu_ppo
set: easy
method: bc
algo: ppo
network: [crelu]
steps_per_task: 3000000
seed: 0
eval_episodes: 50
