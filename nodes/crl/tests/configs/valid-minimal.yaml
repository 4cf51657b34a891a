name: ok
tasks: [push]
method: rnd
algo: sac
steps_per_task: 10
