# The paper's Figure 1 with PPO: sweep-into -> push-wall -> window-close,
# fine-tuning and R&D, 3M env steps per task (the paper's budget), evaluation
# every 150k steps (10 PPO iterations, as the official vpg.py), 50
# deterministic episodes on every task, seeds 0-2. R&D resets its online
# learner for every task, so its online curves are each task's from-scratch
# curve (Figure 1 (a), (b)) and its R&D rows give R_single for fine-tuning's
# negative transfer.
#   nice -n 19 crl experiment launch_configs/experiments/fig1_ppo.yaml   # start / continue
#   crl experiment launch_configs/experiments/fig1_ppo.yaml --status
name: fig1_ppo
runs_dir: fig1
results_dir: results/fig1_ppo
seeds: [0, 1, 2]
sequences:
  - id: rnd_ppo
    config: ../fig1_rnd_ppo.yaml
  - id: finetune_ppo
    config: ../fig1_finetune_ppo.yaml
    reference: rnd_ppo
