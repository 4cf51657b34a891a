name: bad
tasks: [push-the-moon]
method: rnd
algo: sac
steps_per_task: 10
