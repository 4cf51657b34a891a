# ClonEx + CReLU on the Hard sequence (the paper's Table 1 baseline).
name: hard_clonex_crelu_sac
set: hard
method: clonex
algo: sac
network: [crelu]
steps_per_task: 3000000
seed: 0
