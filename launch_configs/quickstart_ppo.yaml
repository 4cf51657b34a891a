# The node graph with PPO (`crl run launch_configs/quickstart_ppo.yaml`): R&D
# on two tasks through DDS, a few minutes on 2 cores, with the paper's PPO
# (15k-step iterations). The driver serves num_envs = 30 copies of the task,
# one episode each per iteration, and one lockstep exchange carries a step of
# half of them: the DDS round trip (~0.4 ms here) is paid once per 15 env steps
# instead of at every step, and hidden behind the other half's env steps (the
# learner overlaps the two halves; `crl bench graph` measures graph against
# in-process). Budgets are far too small to learn; the paper-sized runs are
# the other files in this folder (one env, as in the paper).
name: quickstart-ppo
tasks: [reach, handle-press]
method: rnd
algo: ppo
steps_per_task: 30000
seed: 0
eval_every_steps: 30000
eval_episodes: 1
num_envs: 30
distill:
  data: sampled_rollouts
  data_size: 4000
  expert_states_per_task: 2000
