# R&D on PPO over the Hard sequence.
name: hard_rnd_ppo
set: hard
method: rnd
algo: ppo
steps_per_task: 3000000
eval_every_steps: 150000  # every 10 PPO iterations, as the official vpg.py:450
seed: 0
