# Figure 1 with SAC at a REDUCED budget: 500k env steps per task (the paper:
# 3M; SAC does 200-500 updates/s on one core of these machines, so 3M steps
# are 2-4 hours per task and run), the same for both arms; evaluation every
# 100k steps, 50 deterministic episodes, seeds 0-2.
name: fig1_sac
runs_dir: fig1_sac
results_dir: results/fig1_sac
seeds: [0, 1, 2]
overrides:
  steps_per_task: 500000
  eval_every_steps: 100000
sequences:
  - id: rnd_sac
    config: ../fig1_rnd_sac.yaml
  - id: finetune_sac
    config: ../fig1_finetune_sac.yaml
    reference: rnd_sac
