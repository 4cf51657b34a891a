name: dedup_bench
tasks: [sweep-into, push-wall]
method: rnd
algo: ppo
steps_per_task: 30000
seed: 0
eval_every_steps: 15000
eval_episodes: 50
distill:
  data_size: 100000
