"""Probes a driver (nodes/sim_node, or mw_driver.py) for the driver contract
from an independent Python Cyclone DDS peer (types: crl_idl.py). Run against
a driver on --domain that is not engaged by anyone else; prints one JSON line
with everything it saw and exits 0, or exits 1 with the first broken promise
on stderr. The caller checks the driver's own counters afterwards:

  switch_task: known task ok, unknown task ok=false + known_tasks;
  engage /probe; reset -> Observation (episode e, step 0, 39 values), also
  on rt/crl/sim/observation, and JointState samples on rt/joint_states;
  rosgraph_msgs/Clock samples on rt/clock, if the driver publishes them (reported);
  a valid action for (e, 0) -> observation (e, 1);
  the same action for (e, 0) again (its sender lost the answer) -> the same
  observation (e, 1) again, nothing stepped;
  then dropped, each with no observation in --quiet seconds:
    stale    (e, 5) (neither the current step nor the one just answered),
    short    (e, 1) with 3 values,
    nan      (e, 1) with a NaN,
    other    (e, 1) from a source that is not engaged;
  a valid action for (e, 1) -> observation (e, 2) is the next one published;
  engage=false releases the driver; an action after that is not stepped.

Counters the driver must end with: steps=2, resets=1, stale=1, repeats=1,
invalid=2, not_engaged=2, switches=1.
"""

import argparse
import json
import math
import sys
import time

from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

import crl_idl as idl

ME = "/probe"


class Broken(Exception):
    pass


def check(cond, what):
    if not cond:
        raise Broken(what)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--task", default="push")
    ap.add_argument("--quiet", type=float, default=1.0, help="seconds without an observation that prove a drop")
    ap.add_argument("--timeout", type=float, default=20.0)
    a = ap.parse_args()
    dp = DomainParticipant(a.domain)
    obs_r = DataReader(dp, Topic(dp, idl.OBSERVATION, idl.Observation_), qos=idl.RELIABLE)
    joints_r = DataReader(dp, Topic(dp, idl.JOINT_STATES, idl.JointState_), qos=idl.SENSOR)
    clock_r = DataReader(dp, Topic(dp, idl.CLOCK, idl.Clock_), qos=idl.SENSOR)
    clocks = []
    act_w = DataWriter(dp, Topic(dp, idl.ACTION, idl.Action_), qos=idl.RELIABLE)
    switch = idl.ServiceClient(dp, "/crl/sim/switch_task")
    reset = idl.ServiceClient(dp, "/crl/sim/reset")
    engage = idl.ServiceClient(dp, "/crl/sim/engage")
    out = {}
    joints = []

    def drain_joints():
        joints.extend(idl.take(joints_r, 64))
        clocks.extend(c.clock.sec * 1_000_000_000 + c.clock.nanosec for c in idl.take(clock_r, 64))

    def next_obs(timeout):
        end = time.time() + timeout
        while time.time() < end:
            got = idl.take(obs_r, 1)
            drain_joints()
            if got:
                return got[0]
            time.sleep(0.002)
        return None

    def act(episode, step, values, source=ME):
        act_w.write(idl.Action_(header=idl.Header_(stamp=idl.now_stamp(), frame_id=""), episode=episode, step=step,
                                action=values, source=source))

    try:
        r = switch.call(a.timeout, task=a.task, goal=[], reset_networks=False)
        check(r.ok, f"switch_task {a.task}: {r.message}")
        r = switch.call(a.timeout, task="no-such-task", goal=[], reset_networks=False)
        check(not r.ok, "switch_task accepted an unknown task")
        out["unknown_task"] = dict(ok=r.ok, message=r.message, known_tasks=list(r.known_tasks))

        # Our subscriptions must be matched before anything is published.
        end = time.time() + a.timeout
        while not (obs_r.get_matched_publications() and joints_r.get_matched_publications()
                   and act_w.get_matched_subscriptions()) and time.time() < end:
            time.sleep(0.02)
        check(time.time() < end, "observation/joint_states/action endpoints did not match")
        time.sleep(0.3)

        r = engage.call(a.timeout, driver=ME, engage=True)
        check(r.ok and r.driver == ME, f"engage: ok={r.ok} driver={r.driver!r} {r.message}")
        r = engage.call(a.timeout, driver="", engage=True)
        check(not r.ok and r.driver == ME, f"engage with an empty driver: ok={r.ok} driver={r.driver!r}")

        r = reset.call(a.timeout, seed=0)
        check(r.ok, f"reset: {r.message}")
        first = r.observation
        e = first.episode
        check(first.step == 0 and e >= 1, f"reset observation is (episode {e}, step {first.step})")
        check(len(first.observation) == 39 and all(math.isfinite(x) for x in first.observation),
              f"reset observation has {len(first.observation)} values")
        check(first.task == a.task and not first.truncated and not first.success and first.reward == 0.0,
              f"reset observation: task {first.task!r} truncated {first.truncated} reward {first.reward}")
        o = next_obs(a.timeout)
        check(o is not None, "the reset observation was not published")
        check((o.episode, o.step, list(o.observation)) == (e, 0, list(first.observation)),
              "published reset observation differs from the reset reply")
        out["reset"] = dict(episode=e, step=0, task=o.task, frame_id=o.header.frame_id, obs=list(o.observation))

        act(e, 0, [0.5, -0.25, 0.1, 1.0])
        o1 = next_obs(a.timeout)
        check(o1 is not None, "no observation after a valid action")
        check((o1.episode, o1.step) == (e, 1), f"valid action -> (episode {o1.episode}, step {o1.step}), want ({e}, 1)")
        check(len(o1.observation) == 39 and math.isfinite(o1.reward) and not o1.truncated, "step observation")
        check(o1.observation != first.observation, "the step did not move the simulation")
        out["step1"] = dict(episode=o1.episode, step=o1.step, reward=o1.reward, success=o1.success, obs=list(o1.observation))

        act(e, 0, [0.5, -0.25, 0.1, 1.0])
        o = next_obs(a.timeout)
        check(o is not None, "a repeat of the action just answered got no observation")
        check((o.episode, o.step, list(o.observation), o.reward) == (e, 1, list(o1.observation), o1.reward),
              f"a repeat was answered with (episode {o.episode}, step {o.step}), not the same observation (e, 1)")
        out["repeat"] = True

        dropped = {}
        for name, (ep, st, vals, src) in {
            "stale": (e, 5, [0.5, -0.25, 0.1, 1.0], ME),
            "short": (e, 1, [0.0, 0.0, 0.0], ME),
            "nan": (e, 1, [0.0, float("nan"), 0.0, 0.0], ME),
            "other_source": (e, 1, [0.0, 0.0, 0.0, 0.0], "/someone_else"),
        }.items():
            act(ep, st, vals, src)
            o = next_obs(a.quiet)
            check(o is None, f"{name} action was stepped: got (episode {o and o.episode}, step {o and o.step})")
            dropped[name] = True
        out["dropped"] = dropped

        act(e, 1, [0.0, 0.0, 0.0, 0.0])
        o2 = next_obs(a.timeout)
        check(o2 is not None, "no observation after the second valid action")
        check((o2.episode, o2.step) == (e, 2), f"second valid action -> (episode {o2.episode}, step {o2.step}), want ({e}, 2)")

        r = engage.call(a.timeout, driver=ME, engage=False)
        check(r.ok and r.driver == "", f"release: ok={r.ok} driver={r.driver!r}")
        act(e, 2, [0.0, 0.0, 0.0, 0.0])
        o = next_obs(a.quiet)
        check(o is None, "an action was stepped after the driver was released")

        drain_joints()
        check(joints, "no JointState sample on rt/joint_states")
        js = joints[-1]
        out["joint_states"] = dict(count=len(joints), name=list(js.name), position=list(js.position),
                                   velocity=len(js.velocity), effort=len(js.effort))
        check(len(js.name) == len(js.position) > 0, f"JointState: {len(js.name)} names, {len(js.position)} positions")
        out["clock_nanos"] = clocks
        print(json.dumps(out), flush=True)
        return 0
    except (Broken, TimeoutError) as err:
        print(f"driver contract broken: {err}", file=sys.stderr)
        print(json.dumps(out), file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
