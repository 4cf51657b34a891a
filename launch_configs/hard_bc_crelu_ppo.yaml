# ClonEx (BC, the paper's PPO ClonEx) + CReLU on the Hard sequence (the paper's Table 1 baseline, PPO column; 3M steps per task).
name: hard_bc_crelu_ppo
set: hard
method: bc
algo: ppo
network: [crelu]
steps_per_task: 3000000
eval_every_steps: 150000  # every 10 PPO iterations, as the official vpg.py:450
seed: 0
eval_episodes: 50
