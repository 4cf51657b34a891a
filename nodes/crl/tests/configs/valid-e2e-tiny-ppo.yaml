# The node graph with PPO: R&D on two tasks, tiny budgets. Covers PPO in the
# learner node (rollout updates through the driver), distillation data from
# sampled rollouts of the online policy through the driver, and the
# distiller taking PPO's policy as the online actor.
name: e2e-tiny-ppo
tasks: [reach, button-press]
method: rnd
algo: ppo
steps_per_task: 1000
seed: 5
eval_every_steps: 1000
eval_episodes: 1
ppo:
  steps_per_iteration: 500
  epochs: 2
  minibatch_size: 250
distill:
  data: sampled_rollouts
  data_size: 600
  epochs: 2
  expert_states_per_task: 300
