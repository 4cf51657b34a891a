# A short R&D run: two easy tasks, small budgets (the main job once the node graph lands).
name: quickstart
tasks: [handle-press, door-close]
method: rnd
algo: sac
steps_per_task: 100000
seed: 0
eval_episodes: 10
