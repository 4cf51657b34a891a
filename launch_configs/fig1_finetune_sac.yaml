# Figure 1 of the paper (SAC): sweep-into -> push-wall -> window-close with
# finetune, the paper's budget (3M env steps per task; the experiment spec
# experiments/fig1_sac.yaml reduces it for these machines), evaluation every
# 1e5 env steps (the paper), 50 deterministic episodes on every task.
name: fig1_finetune_sac
tasks: [sweep-into, push-wall, window-close]
method: finetune
algo: sac
steps_per_task: 3000000
seed: 0
eval_every_steps: 100000
eval_episodes: 50
