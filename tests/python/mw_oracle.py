"""Python Meta-World 3.1.1 (MuJoCo 3.3.0) as the reference for the Rust environment.

Every command prints JSON on stdout; the Rust tests and `crl env compare` call it.

  goals TASK --seed S --n N            MT1(TASK, S).train_tasks[:N] goal vectors (rand_vec)
  rollout TASK --rand-vec JSON (--actions FILE | --policy scripted|random) [--steps T] [--seed S]
                                       one JSON line per step: action, obs, reward, info, state
  scripted TASK --seed S --n N         scripted-policy success over the first N MT1 goals
  bench TASK --steps T --seed S        env steps/s on uniform random actions
  mt50-goals --seeds 0-9               per seed, each env's goal in MT50(seed): the first train
                                       task of that env (the paper's code, task_sampler.py)
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings

import numpy as np

warnings.filterwarnings("ignore")

import metaworld  # noqa: E402
from metaworld import policies  # noqa: E402
from metaworld.env_dict import ALL_V3_ENVIRONMENTS  # noqa: E402

MAX_STEPS = 500


def versioned(task: str) -> str:
    base = task.removesuffix("-v2").removesuffix("-v3")
    return f"{base}-v3"


def policy_for(task: str):
    name = "Sawyer" + "".join(p.capitalize() for p in versioned(task).split("-")) + "Policy"
    # e.g. SawyerFaucetOpenV3Policy
    name = name.replace("V3Policy", "V3Policy")
    if not hasattr(policies, name):  # e.g. peg-insert-side: SawyerPegInsertionSideV3Policy
        return policies.ENV_POLICY_MAP[versioned(task)]()
    return getattr(policies, name)()


def mt1(task: str, seed: int):
    return metaworld.MT1(versioned(task), seed=seed)


def make_env(task: str, rand_vec, seed: int = 0):
    """An env with the goal frozen to rand_vec and the goal visible (as in MT1)."""
    bench = mt1(task, seed)
    env = bench.train_classes[versioned(task)]()
    env.set_task(bench.train_tasks[0])
    env._last_rand_vec = np.asarray(rand_vec, dtype=np.float64)
    return env


SKIP_ATTRS = {"init_qpos", "init_qvel", "_prev_obs", "_last_stable_obs", "_last_rand_vec", "hand_low",
              "hand_high", "mocap_low", "mocap_high", "action_scale", "action_rot_scale", "width", "height"}


def task_attrs(env) -> dict:
    out = {}
    for k, v in sorted(vars(env).items()):
        if k in SKIP_ATTRS:
            continue
        if isinstance(v, np.ndarray) and v.dtype.kind == "f" and v.ndim == 1 and v.size <= 16:
            out[k] = [float(x) for x in v]
        elif isinstance(v, (float, np.floating)) and not isinstance(v, bool):
            out[k] = [float(v)]
    return out


def state(env, prev_obs) -> dict:
    d = env.data
    return {
        "qpos": d.qpos.tolist(),
        "qvel": d.qvel.tolist(),
        "mocap_pos": d.mocap_pos.reshape(-1).tolist(),
        "mocap_quat": d.mocap_quat.reshape(-1).tolist(),
        "qacc_warmstart": d.qacc_warmstart.tolist(),
        "act": d.act.tolist(),
        "ctrl": d.ctrl.tolist(),
        "curr_path_length": int(env.curr_path_length),
        "prev_obs": [float(x) for x in prev_obs],
        "rand_vec": [float(x) for x in env._last_rand_vec],
        "init_tcp": [float(x) for x in env.init_tcp],
        "init_left_pad": [float(x) for x in env.init_left_pad],
        "init_right_pad": [float(x) for x in env.init_right_pad],
        "obj_init_pos": [float(x) for x in env.obj_init_pos],
        "target_pos": [float(x) for x in env._target_pos],
        "task": task_attrs(env),
    }


def info_json(info: dict) -> dict:
    return {k: (bool(v) if k == "success" else float(v)) for k, v in info.items()}


def cmd_goals(a):
    tasks = mt1(a.task, a.seed).train_tasks[: a.n]
    import pickle

    print(json.dumps([pickle.loads(t.data)["rand_vec"].tolist() for t in tasks]))


def cmd_mt50_goals(a):
    """{"seeds": {seed: {task: rand_vec}}} with task names without the -v3 suffix."""
    import pickle

    lo, hi = (int(x) for x in a.seeds.split("-"))
    out = {}
    for seed in range(lo, hi + 1):
        mt50 = metaworld.MT50(seed=seed)
        first = {}
        for t in mt50.train_tasks:  # grouped by env in order; the first one per env is the paper's goal
            name = t.env_name[: -len("-v3")] if t.env_name.endswith("-v3") else t.env_name
            if name not in first:
                first[name] = [float(x) for x in pickle.loads(t.data)["rand_vec"]]
        out[str(seed)] = dict(sorted(first.items()))
    print(json.dumps({"source": f"metaworld {metaworld.__version__ if hasattr(metaworld, '__version__') else '3.1.1'}: MT50(seed).train_tasks, first task per env", "seeds": out}, indent=1))


def cmd_rollout(a):
    env = make_env(a.task, json.loads(a.rand_vec), a.seed)
    rng = np.random.default_rng(a.seed)
    actions = None
    if a.actions:
        src = sys.stdin if a.actions == "-" else open(a.actions)
        actions = [json.loads(line) for line in src if line.strip()]
    policy = policy_for(a.task) if a.policy == "scripted" else None
    obs, _ = env.reset()
    print(json.dumps({"step": 0, "obs": obs.tolist(), "state": state(env, env._prev_obs)}))
    steps = len(actions) if actions is not None else a.steps
    for t in range(steps):
        if actions is not None:
            act = np.asarray(actions[t], dtype=np.float64)
        elif policy is not None:
            act = policy.get_action(obs).astype(np.float64)
        else:
            act = rng.uniform(-1, 1, 4)
        prev = env._prev_obs.copy()
        obs, reward, _, truncated, info = env.step(act)
        st = state(env, prev)
        print(json.dumps({"step": t + 1, "action": act.tolist(), "obs": obs.tolist(), "reward": float(reward),
                          "truncated": bool(truncated), "info": info_json(info), "state": st}))
        if truncated:
            break


def cmd_scripted(a):
    import pickle

    bench = mt1(a.task, a.seed)
    env = bench.train_classes[versioned(a.task)]()
    policy = policy_for(a.task)
    results = []
    for task in bench.train_tasks[: a.n]:
        env.set_task(task)
        obs, _ = env.reset()
        first = None
        for t in range(MAX_STEPS):
            obs, _, _, truncated, info = env.step(policy.get_action(obs))
            if info["success"]:
                first = t + 1
                break
            if truncated:
                break
        results.append({"rand_vec": pickle.loads(task.data)["rand_vec"].tolist(), "first_success": first})
    rate = sum(r["first_success"] is not None for r in results) / len(results)
    print(json.dumps({"task": a.task, "success_rate": rate, "episodes": results}))


def cmd_bench(a):
    bench = mt1(a.task, a.seed)
    env = bench.train_classes[versioned(a.task)]()
    env.set_task(bench.train_tasks[0])
    rng = np.random.default_rng(a.seed)
    actions = rng.uniform(-1, 1, (a.steps, 4))
    env.reset()
    n = 0
    t0 = time.perf_counter()
    for act in actions:
        _, _, _, truncated, _ = env.step(act)
        n += 1
        if truncated:
            env.reset()
    dt = time.perf_counter() - t0
    print(json.dumps({"task": a.task, "steps": n, "seconds": dt, "steps_per_sec": n / dt}))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    g = sub.add_parser("goals")
    g.add_argument("task")
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--n", type=int, default=50)
    r = sub.add_parser("rollout")
    r.add_argument("task")
    r.add_argument("--rand-vec", required=True)
    r.add_argument("--actions")
    r.add_argument("--policy", choices=["scripted", "random"], default="random")
    r.add_argument("--steps", type=int, default=MAX_STEPS)
    r.add_argument("--seed", type=int, default=0)
    s = sub.add_parser("scripted")
    s.add_argument("task")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--n", type=int, default=50)
    b = sub.add_parser("bench")
    b.add_argument("task")
    b.add_argument("--steps", type=int, default=5000)
    b.add_argument("--seed", type=int, default=0)
    m = sub.add_parser("mt50-goals")
    m.add_argument("--seeds", default="0-9")
    a = p.parse_args()
    if a.cmd == "mt50-goals":
        return cmd_mt50_goals(a)
    if versioned(a.task) not in ALL_V3_ENVIRONMENTS:
        sys.exit(f"unknown task {a.task}")
    {"goals": cmd_goals, "rollout": cmd_rollout, "scripted": cmd_scripted, "bench": cmd_bench}[a.cmd](a)


if __name__ == "__main__":
    main()
