# ClonEx + InFeR on the Random sequence (the paper's Table 1 baseline, SAC column; paper's code: 3M steps per task).
name: random_clonex_infer_sac
set: random
method: clonex
algo: sac
network: [infer]
steps_per_task: 3000000
seed: 0
eval_episodes: 50
