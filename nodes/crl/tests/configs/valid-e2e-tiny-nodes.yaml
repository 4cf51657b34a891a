# The node-graph end-to-end test: two tasks, tiny budgets (nothing is learned;
# the test checks the graph runs and writes a complete results directory).
name: e2e-tiny-nodes
tasks: [reach, button-press]
method: rnd
algo: sac
steps_per_task: 1200
seed: 3
eval_every_steps: 1200
eval_episodes: 1
sac:
  warmup_steps: 600
  update_every_steps: 100
distill:
  data_size: 1200
  epochs: 2
  expert_states_per_task: 500
# The graph declared in the launch file (ROS 2 launch-YAML shape); the policy
# node under another name (its services keep their names in /crl).
nodes:
  - node: {pkg: crl, exec: sim_node, param: [{name: seed, value: 3}]}
  - node: {pkg: crl, exec: learner_node}
  - node: {pkg: crl, exec: distiller_node}
  - node: {pkg: crl, exec: policy_node, name: policy_a}
  - node: {pkg: crl, exec: coordinator_node}
