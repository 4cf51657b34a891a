# A CI-sized experiment on the built-in toy tasks (tests/experiment.rs):
# R&D and fine-tuning x 2 seeds, a few thousand env steps each.
name: toy-exp
task_set: toy
seeds: [1, 2]
sequences:
  - id: rnd
    sequence: &toy
      name: toy-rnd
      tasks: [toy-a, toy-b]
      method: rnd
      algo: sac
      shared_head: true
      steps_per_task: 3000
      eval_every_steps: 500
      eval_episodes: 5
      sac:
        actor: {hidden: [32, 32], activation: relu, layer_norm: none, infer_heads: 0}
        critic: {hidden: [32, 32], activation: relu, layer_norm: none, infer_heads: 0}
        warmup_steps: 300
        update_every_steps: 50
        buffer_size: 20000
      distill: {data_size: 1000, expert_states_per_task: 300}
  - id: finetune
    reference: rnd
    sequence:
      <<: *toy
      name: toy-finetune
      method: finetune
