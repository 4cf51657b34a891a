# R&D on PPO over the Hard sequence.
name: hard_rnd_ppo
set: hard
method: rnd
algo: ppo
steps_per_task: 3000000
seed: 0
