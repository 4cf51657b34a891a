# The quickstart graph declared node by node, as a ROS 2 launch file declares
# it (`- node: {pkg, exec, name, namespace, param, remap}`): this is the graph
# `crl run`/`crl launch` start when a config has no `nodes` section. Leave a
# node out to run it elsewhere on the DDS domain (a real arm's driver instead
# of sim_node, a learner on another host); `config` and `out` are set by the
# launcher. Checked before anything starts: `crl check-config FILE`.
name: quickstart_nodes
tasks: [reach, handle-press]
method: rnd
algo: sac
steps_per_task: 4000
seed: 0
eval_every_steps: 4000
eval_episodes: 1
sac:
  warmup_steps: 1000
distill:
  data_size: 4000
  expert_states_per_task: 2000
nodes:
  - node:
      pkg: crl
      exec: sim_node
      name: sim
      namespace: /crl
      param:
        - name: seed
          value: 0
  - node: {pkg: crl, exec: learner_node}
  - node: {pkg: crl, exec: distiller_node}
  - node: {pkg: crl, exec: policy_node}
  - node: {pkg: crl, exec: coordinator_node}
