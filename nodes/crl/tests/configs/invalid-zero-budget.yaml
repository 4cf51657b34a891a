name: bad
set: hard
method: rnd
algo: sac
steps_per_task: 0
