name: bad
set: hard
method: rnd
algo: sac
steps_per_task: 10
step_per_task: 5
