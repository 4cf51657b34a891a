# The main job (scripts/run.sh): the paper's point in ~15 minutes on 2 cores.
# PPO learns sweep-into, then push-wall: fine-tuning carries its networks
# over, R&D resets its online learner for push-wall and distils both experts
# into one offline actor. One seed (0): a demonstration, not a result (the
# results with seeds are fig1_ppo.yaml and the others here).
name: demo
results_dir: results/demo
seeds: [0]
sequences:
  - id: rnd
    config: ../demo_rnd_ppo.yaml
  - id: finetune
    config: ../demo_finetune_ppo.yaml
    reference: rnd
