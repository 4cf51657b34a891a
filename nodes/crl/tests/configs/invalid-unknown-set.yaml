name: bad
set: medium
method: rnd
algo: sac
steps_per_task: 10
