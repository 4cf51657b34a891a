# A CI-sized two-task study with partial resets on the built-in toy tasks
# (tests/experiment.rs): one pair, every second task also run with the
# actor, the critic, PPO's log std, and both actor and critic at their fresh
# initialisation (the last must be the from-scratch run, bit for bit).
name: toy-resets
task_set: toy
seeds: [3]
study:
  algo: ppo
  groups:
    first: [toy-a]
    second: [toy-b]
  rows: [first]
  cols: [second]
  diagonal: false
  resets: [[actor], [critic], [log_std], [actor, critic]]
  sequence:
    name: toy-study
    tasks: [toy-a]
    method: finetune
    algo: ppo
    steps_per_task: 2000
    eval_every_steps: 1000
    eval_episodes: 3
    ppo:
      policy: {hidden: [16, 16], activation: tanh, layer_norm: none, infer_heads: 0}
      value: {hidden: [16, 16], activation: tanh, layer_norm: none, infer_heads: 0}
      steps_per_iteration: 500
      epochs: 2
      minibatch_size: 250
