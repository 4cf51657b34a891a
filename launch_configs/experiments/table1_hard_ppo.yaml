# A slice of the paper's Table 1: the Hard sequence (8 tasks) with PPO,
# fine-tuning, BC (ClonEx without exploration, the paper's PPO variant) and
# R&D, seeds 0-2, at a REDUCED budget of 1M env steps per task (the paper:
# 3M). R&D's reset online learners give R_single for the others' NT.
name: table1_hard_ppo
runs_dir: table1_hard_ppo
results_dir: results/table1_hard_ppo
seeds: [0, 1, 2]
overrides:
  steps_per_task: 1000000
  eval_every_steps: 150000
sequences:
  - id: rnd_ppo
    config: ../hard_rnd_ppo.yaml
  - id: finetune_ppo
    config: ../hard_finetune_ppo.yaml
    reference: rnd_ppo
  - id: bc_ppo
    config: ../hard_bc_ppo.yaml
    reference: rnd_ppo
