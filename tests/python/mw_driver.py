"""A second driver, in another language: Python Meta-World 3.1.1 (MuJoCo 3.3.0)
behind the driver contract of DESIGN.md, over Python Cyclone DDS with the
hand-written ROS 2 types of crl_idl.py. It keeps the contract exactly as
nodes/sim_node does, so the other nodes cannot tell the two apart:

- publishes rt/crl/sim/observation (crl_msgs/Observation, reliable keep-last
  10) after every reset and accepted step, rt/joint_states
  (sensor_msgs/JointState, best-effort keep-last 5) and rt/crl/sim/ee_pose
  (geometry_msgs/PoseStamped, best-effort);
- subscribes rt/crl/sim/action (crl_msgs/Action, reliable keep-last 10) and
  steps once per action whose source is the engaged driver and whose
  (episode, step) is the current one; a repeat of the action just answered
  gets the same observation again; others are dropped and counted, in
  sim_node's order: not_engaged, stale, after_end, invalid (length != 4 or
  NaN/inf);
- serves /crl/sim/switch_task (unknown task -> ok=false with the 50 known
  tasks; `goal` = rand_vec, empty: MT1(task, seed) train task 0),
  /crl/sim/reset (new episode; returns and publishes its first observation)
  and /crl/sim/engage, with rmw_cyclonedds request/reply headers.

  mw_driver.py --domain D [--task reach] [--goal JSON] [--seed 0] [--timeout 120]

Prints {"ready": ...} once serving, and the counters as one JSON line when
stdin is closed (or at --timeout).
"""

from __future__ import annotations

import argparse
import json
import math
import pickle
import sys
import threading
import time

import mujoco
import numpy as np
from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState, WaitSet
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

import crl_idl as idl
from mw_oracle import make_env, mt1, versioned
from metaworld.env_dict import ALL_V3_ENVIRONMENTS

ARM_JOINTS = ["right_j0", "right_j1", "right_j2", "right_j3", "right_j4", "right_j5", "right_j6", "r_close", "l_close"]
ACT_DIM = 4
KNOWN_TASKS = sorted(name.removesuffix("-v3") for name in ALL_V3_ENVIRONMENTS)


def default_goal(task: str, seed: int) -> list[float]:
    """MT1(task, seed) train task 0's rand_vec."""
    return pickle.loads(mt1(task, seed).train_tasks[0].data)["rand_vec"].tolist()


def emit(obj):
    print(json.dumps(obj), flush=True)


class Driver:
    def __init__(self, dp, task: str, goal: list[float] | None, seed: int):
        self.seed = seed
        self.episode = 0
        self.step = 0
        self.live = False
        self.driver = ""
        self.last_obs = None  # the observation of the step just taken (answered again on a repeat)
        self.stats = dict(steps=0, resets=0, stale=0, repeats=0, not_engaged=0, invalid=0, after_end=0, switches=0)
        self.make(task, goal)
        self.obs_w = DataWriter(dp, Topic(dp, idl.OBSERVATION, idl.Observation_), qos=idl.RELIABLE)
        self.joints_w = DataWriter(dp, Topic(dp, idl.JOINT_STATES, idl.JointState_), qos=idl.SENSOR)
        self.pose_w = DataWriter(dp, Topic(dp, idl.EE_POSE, idl.PoseStamped_), qos=idl.SENSOR)
        self.actions = DataReader(dp, Topic(dp, idl.ACTION, idl.Action_), qos=idl.RELIABLE)
        self.servers = [
            idl.ServiceServer(dp, "/crl/sim/switch_task", self.on_switch_task),
            idl.ServiceServer(dp, "/crl/sim/reset", self.on_reset),
            idl.ServiceServer(dp, "/crl/sim/engage", self.on_engage),
        ]
        self.waitset = WaitSet(dp)
        mask = SampleState.Any | ViewState.Any | InstanceState.Any
        self.conditions = [ReadCondition(self.actions, mask)] + [ReadCondition(s.reader, mask) for s in self.servers]
        for c in self.conditions:
            self.waitset.attach(c)

    def make(self, task: str, goal: list[float] | None):
        goal = list(goal) if goal else default_goal(task, self.seed)
        env = make_env(task, goal, self.seed)
        self.env, self.task, self.goal = env, task, goal
        m = env.model
        self.joint_adr = []
        for name in ARM_JOINTS:
            j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if j >= 0:
                self.joint_adr.append((name, int(m.jnt_qposadr[j])))

    # -- messages --------------------------------------------------------------
    def header(self):
        return idl.Header_(stamp=idl.now_stamp(), frame_id="world")

    def observation(self, obs, reward: float, success: bool, truncated: bool):
        return idl.Observation_(
            header=self.header(), task=self.task, episode=self.episode, step=self.step,
            observation=[float(x) for x in obs], reward=float(reward), success=bool(success),
            truncated=bool(truncated), terminated=False,
        )

    def publish(self, o):
        self.obs_w.write(o)
        qpos = self.env.data.qpos
        self.joints_w.write(idl.JointState_(
            header=self.header(), name=[n for n, _ in self.joint_adr],
            position=[float(qpos[a]) for _, a in self.joint_adr], velocity=[], effort=[],
        ))
        p = self.env.tcp_center
        self.pose_w.write(idl.PoseStamped_(header=self.header(), pose=idl.Pose_(
            position=idl.Point_(x=float(p[0]), y=float(p[1]), z=float(p[2])),
            orientation=idl.Quaternion_(x=0.0, y=1.0, z=0.0, w=0.0),
        )))

    # -- services --------------------------------------------------------------
    def on_switch_task(self, req):
        if req.task not in KNOWN_TASKS:
            return dict(ok=False, message=f"unknown task {req.task!r}", known_tasks=KNOWN_TASKS)
        try:
            self.make(req.task, list(req.goal))
        except Exception as e:  # a goal of the wrong length, ...
            return dict(ok=False, message=f"{type(e).__name__}: {e}", known_tasks=KNOWN_TASKS)
        self.live = False
        self.stats["switches"] += 1
        return dict(ok=True, message=f"goal {self.goal}", known_tasks=[])

    def on_reset(self, req):
        obs, _ = self.env.reset()
        self.episode += 1
        self.step = 0
        self.live = True
        self.stats["resets"] += 1
        o = self.observation(obs, 0.0, False, False)
        self.publish(o)
        return dict(ok=True, message="", observation=o)

    def on_engage(self, req):
        if req.engage:
            if not req.driver:
                return dict(ok=False, message="engage: driver name is empty", driver=self.driver)
            self.driver = req.driver
        elif not req.driver or req.driver == self.driver:
            self.driver = ""
        return dict(ok=True, message="", driver=self.driver)

    # -- lockstep stepping -----------------------------------------------------
    def on_action(self, a):
        if not self.driver or a.source != self.driver:
            self.stats["not_engaged"] += 1
            return
        if a.episode != self.episode or a.step != self.step:
            # A repeat of the action just answered (its sender lost the
            # observation, a lossy link): the same observation again.
            last = self.last_obs
            if a.episode == self.episode and a.step + 1 == self.step and last is not None and last.step == self.step:
                self.stats["repeats"] += 1
                self.obs_w.write(last)
                return
            self.stats["stale"] += 1
            return
        if not self.live:
            self.stats["after_end"] += 1
            return
        act = list(a.action)
        if len(act) != ACT_DIM or not all(math.isfinite(v) for v in act):
            self.stats["invalid"] += 1
            return
        obs, reward, _terminated, truncated, info = self.env.step(np.asarray(act, dtype=np.float64))
        self.step += 1
        self.stats["steps"] += 1
        if truncated:
            self.live = False
        self.last_obs = self.observation(obs, reward, bool(info["success"]), truncated)
        self.publish(self.last_obs)

    def spin_once(self, timeout_s: float):
        self.waitset.wait(duration(seconds=timeout_s))
        for s in self.servers:
            s.poll()
        for a in idl.take(self.actions):
            self.on_action(a)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--task", default="reach")
    ap.add_argument("--goal", help="JSON list: the rand_vec (default: MT1(task, seed) train task 0)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--timeout", type=float, default=120.0)
    a = ap.parse_args()
    if versioned(a.task) not in ALL_V3_ENVIRONMENTS:
        sys.exit(f"unknown task {a.task}")
    dp = DomainParticipant(a.domain)
    d = Driver(dp, a.task, json.loads(a.goal) if a.goal else None, a.seed)
    stop = threading.Event()
    threading.Thread(target=lambda: (sys.stdin.read(), stop.set()), daemon=True).start()
    emit(dict(ready=True, task=d.task, goal=d.goal))
    end = time.time() + a.timeout
    while not stop.is_set() and time.time() < end:
        d.spin_once(0.1)
    emit(dict(stats=d.stats))
    return 0


if __name__ == "__main__":
    sys.exit(main())
