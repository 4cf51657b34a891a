name: bad
set: hard
method: magic
algo: sac
steps_per_task: 10
