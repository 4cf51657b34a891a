# The main job's demonstration (scripts/run.sh; launch_configs/experiments/demo.yaml):
# PPO, sweep-into (300k env steps) then push-wall (1.2M), finetune. Budgets are
# smaller than the paper's 3M per task so both arms finish in ~15 minutes on
# 2 cores; everything else is the official protocol, except that R&D distils
# 1e5 states of its expert's deterministic rollouts (official: 1e6; the
# deterministic episodes repeat, so this changes little) to save time.
name: demo_finetune_ppo
tasks: [sweep-into, push-wall]
method: finetune
algo: ppo
steps_per_task: 1200000
task_steps: [300000, 1200000]
seed: 0
eval_every_steps: 150000
eval_episodes: 50
distill:
  data_size: 100000
