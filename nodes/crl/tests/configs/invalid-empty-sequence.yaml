name: bad
tasks: []
method: rnd
algo: sac
steps_per_task: 10
