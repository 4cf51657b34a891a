# The main job (`crl run` with no argument): a short R&D sequence end to end
# through DDS (sim, learner, distiller, policy, coordinator nodes), a few
# minutes on 2 cores. Budgets are far too small to learn these tasks (SAC needs
# ~1e5 steps each here); it shows the whole graph working and writes the
# results directory. The paper-sized runs are the other files in this folder.
name: quickstart
tasks: [reach, handle-press]
method: rnd
algo: sac
steps_per_task: 4000
seed: 0
eval_every_steps: 4000
eval_episodes: 1
# 10 copies of the task, stepped by the driver in two overlapped halves (one
# exchange per 5 env steps, sent while the other half steps; `crl bench graph`
# measures it). 1 is the paper's one env.
num_envs: 10
sac:
  warmup_steps: 1000
distill:
  data_size: 4000
  expert_states_per_task: 2000
