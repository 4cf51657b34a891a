"""Drives a managed (REP-2006) driver node through its lifecycle from an
independent Python Cyclone DDS peer shaped like rmw_cyclonedds (hand-written
lifecycle_msgs types below; the driver's own types from crl_idl.py), as
`ros2 lifecycle get/list/set` and a lifecycle manager would. The node must
start unconfigured (`autostart:=false`). Prints one JSON line with what it
saw and exits 0, or exits 1 with the first broken promise on stderr:

  get_available_states: the primary and transition states with rcl's labels;
  get_state: unconfigured; get_available_transitions: configure, shutdown;
  reset refused (unconfigured); change_state activate: refused, state unchanged;
  change_state by label "configure" (id 0): inactive;
  engage answers; reset refused (inactive);
  activate (id 3): reset -> observation (e, 0); action (e, 0) -> observation (e, 1);
  deactivate: action (e, 1) not stepped (no observation in --quiet seconds);
  activate: reset -> a new episode;
  get_transition_graph: every transition with its callback outcomes;
  shutdown by label from active: answered true; the node then stops.
Every transition_event sample is reported in order ("events").
"""

import argparse
import json
import sys
import time
from dataclasses import dataclass

from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import int64, sequence, uint8, uint64
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

import crl_idl as idl

ME = "/lifecycle_peer"


@dataclass
class State_(IdlStruct, typename="lifecycle_msgs::msg::dds_::State_"):
    id: uint8
    label: str


@dataclass
class Transition_(IdlStruct, typename="lifecycle_msgs::msg::dds_::Transition_"):
    id: uint8
    label: str


@dataclass
class TransitionDescription_(IdlStruct, typename="lifecycle_msgs::msg::dds_::TransitionDescription_"):
    transition: Transition_
    start_state: State_
    goal_state: State_


@dataclass
class TransitionEvent_(IdlStruct, typename="lifecycle_msgs::msg::dds_::TransitionEvent_"):
    timestamp: uint64
    transition: Transition_
    start_state: State_
    goal_state: State_


@dataclass
class ChangeState_Request_(IdlStruct, typename="lifecycle_msgs::srv::dds_::ChangeState_Request_"):
    client_guid: uint64
    sequence: int64
    transition: Transition_


@dataclass
class ChangeState_Response_(IdlStruct, typename="lifecycle_msgs::srv::dds_::ChangeState_Response_"):
    client_guid: uint64
    sequence: int64
    success: bool


# An empty request carries rosidl's placeholder byte.
@dataclass
class GetState_Request_(IdlStruct, typename="lifecycle_msgs::srv::dds_::GetState_Request_"):
    client_guid: uint64
    sequence: int64
    structure_needs_at_least_one_member: uint8


@dataclass
class GetState_Response_(IdlStruct, typename="lifecycle_msgs::srv::dds_::GetState_Response_"):
    client_guid: uint64
    sequence: int64
    current_state: State_


@dataclass
class GetAvailableStates_Request_(IdlStruct, typename="lifecycle_msgs::srv::dds_::GetAvailableStates_Request_"):
    client_guid: uint64
    sequence: int64
    structure_needs_at_least_one_member: uint8


@dataclass
class GetAvailableStates_Response_(IdlStruct, typename="lifecycle_msgs::srv::dds_::GetAvailableStates_Response_"):
    client_guid: uint64
    sequence: int64
    available_states: sequence[State_]


@dataclass
class GetAvailableTransitions_Request_(IdlStruct,
                                       typename="lifecycle_msgs::srv::dds_::GetAvailableTransitions_Request_"):
    client_guid: uint64
    sequence: int64
    structure_needs_at_least_one_member: uint8


@dataclass
class GetAvailableTransitions_Response_(IdlStruct,
                                        typename="lifecycle_msgs::srv::dds_::GetAvailableTransitions_Response_"):
    client_guid: uint64
    sequence: int64
    available_transitions: sequence[TransitionDescription_]


class Broken(Exception):
    pass


def check(cond, what):
    if not cond:
        raise Broken(what)


def describe(d):
    return [d.transition.id, d.transition.label, d.start_state.label, d.goal_state.label]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--node", default="/crl/sim")
    ap.add_argument("--quiet", type=float, default=1.0, help="seconds without an observation that prove a drop")
    ap.add_argument("--timeout", type=float, default=20.0)
    a = ap.parse_args()
    dp = DomainParticipant(a.domain)
    n = a.node
    change = idl.ServiceClient(dp, f"{n}/change_state", (ChangeState_Request_, ChangeState_Response_))
    get_state = idl.ServiceClient(dp, f"{n}/get_state", (GetState_Request_, GetState_Response_))
    states = idl.ServiceClient(dp, f"{n}/get_available_states",
                               (GetAvailableStates_Request_, GetAvailableStates_Response_))
    transitions = idl.ServiceClient(dp, f"{n}/get_available_transitions",
                                    (GetAvailableTransitions_Request_, GetAvailableTransitions_Response_))
    graph = idl.ServiceClient(dp, f"{n}/get_transition_graph",
                              (GetAvailableTransitions_Request_, GetAvailableTransitions_Response_))
    events_r = DataReader(dp, Topic(dp, f"rt{n}/transition_event", TransitionEvent_), qos=idl.RELIABLE)
    obs_r = DataReader(dp, Topic(dp, idl.OBSERVATION, idl.Observation_), qos=idl.RELIABLE)
    act_w = DataWriter(dp, Topic(dp, idl.ACTION, idl.Action_), qos=idl.RELIABLE)
    reset = idl.ServiceClient(dp, "/crl/sim/reset")
    engage = idl.ServiceClient(dp, "/crl/sim/engage")
    out = {}
    events = []

    def state():
        return get_state.call(a.timeout, structure_needs_at_least_one_member=0).current_state.label

    def set_state(id_, label=""):
        r = change.call(a.timeout, transition=Transition_(id=id_, label=label))
        events.extend(describe(e) for e in idl.take(events_r, 64))
        return r.success

    def next_obs(timeout):
        end = time.time() + timeout
        while time.time() < end:
            got = idl.take(obs_r, 1)
            if got:
                return got[0]
            time.sleep(0.002)
        return None

    def act(episode, step):
        act_w.write(idl.Action_(header=idl.Header_(stamp=idl.now_stamp(), frame_id=""), episode=episode, step=step,
                                action=[0.1, 0.0, 0.0, 0.0], source=ME))

    try:
        end = time.time() + a.timeout
        while not (events_r.get_matched_publications() and obs_r.get_matched_publications()
                   and act_w.get_matched_subscriptions()) and time.time() < end:
            time.sleep(0.02)
        check(time.time() < end, "transition_event/observation/action endpoints did not match")
        time.sleep(0.3)

        out["available_states"] = sorted(
            [s.id, s.label] for s in states.call(a.timeout, structure_needs_at_least_one_member=0).available_states)
        out["initial_state"] = state()
        check(out["initial_state"] == "unconfigured", f"starts {out['initial_state']}, not unconfigured")
        out["transitions_unconfigured"] = [
            describe(d) for d in transitions.call(a.timeout, structure_needs_at_least_one_member=0).available_transitions
        ]
        r = reset.call(a.timeout, seed=0)
        check(not r.ok, "reset answered while unconfigured")
        out["reset_unconfigured"] = r.message
        out["activate_from_unconfigured"] = set_state(3)
        out["state_after_refusal"] = state()
        out["configure_by_label"] = set_state(0, "configure")
        out["state_configured"] = state()
        out["transitions_inactive"] = [
            describe(d) for d in transitions.call(a.timeout, structure_needs_at_least_one_member=0).available_transitions
        ]
        r = engage.call(a.timeout, driver=ME, engage=True)
        check(r.ok and r.driver == ME, f"engage while inactive: ok={r.ok} {r.message}")
        r = reset.call(a.timeout, seed=0)
        check(not r.ok, "reset answered while inactive")
        out["reset_inactive"] = r.message

        out["activate"] = set_state(3)
        out["state_active"] = state()
        r = reset.call(a.timeout, seed=0)
        check(r.ok, f"reset while active: {r.message}")
        first = r.observation
        check(next_obs(a.timeout) is not None, "the reset's observation was not published")
        act(first.episode, 0)
        o = next_obs(a.timeout)
        check(o is not None and o.step == 1, f"action (e, 0) while active: {o}")
        out["stepped_active"] = [o.episode, o.step]

        out["deactivate"] = set_state(4)
        out["state_deactivated"] = state()
        act(first.episode, 1)
        o = next_obs(a.quiet)
        check(o is None, f"an action stepped while inactive: {o}")

        out["reactivate"] = set_state(0, "activate")
        r = reset.call(a.timeout, seed=0)
        check(r.ok, f"reset after reactivation: {r.message}")
        out["episodes"] = [first.episode, r.observation.episode]

        out["graph"] = [
            describe(d) for d in graph.call(a.timeout, structure_needs_at_least_one_member=0).available_transitions
        ]
        out["shutdown"] = set_state(0, "shutdown")
        time.sleep(0.5)
        events.extend(describe(e) for e in idl.take(events_r, 64))
        out["events"] = events
    except (Broken, TimeoutError) as e:
        print(f"lifecycle_peer: {e}", file=sys.stderr)
        print(json.dumps(out), file=sys.stderr)
        sys.exit(1)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
