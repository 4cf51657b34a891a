"""A ROS 2 action client for crl_msgs/action/TrainTask written directly on
Python Cyclone DDS (PyPI `cyclonedds`), as rclpy over rmw_cyclonedds puts it
on the wire, for tests/action_interop.rs. Nothing here is generated from the
Rust code under test: the IDL types are written by hand from
msgs/action/TrainTask.action and the ROS 2 action definitions
(unique_identifier_msgs/UUID, action_msgs/GoalInfo, GoalStatus,
GoalStatusArray), with the DDS names ROS 2 uses:

  rq/<action>/_action/send_goalRequest   crl_msgs::action::dds_::TrainTask_SendGoal_Request_
  rr/<action>/_action/send_goalReply     crl_msgs::action::dds_::TrainTask_SendGoal_Response_
  rq/<action>/_action/get_resultRequest  crl_msgs::action::dds_::TrainTask_GetResult_Request_
  rr/<action>/_action/get_resultReply    crl_msgs::action::dds_::TrainTask_GetResult_Response_
  rt/<action>/_action/feedback           crl_msgs::action::dds_::TrainTask_FeedbackMessage_
  rt/<action>/_action/status             action_msgs::msg::dds_::GoalStatusArray_

Requests and replies carry rmw_cyclonedds' request header (client guid u64,
sequence number i64). QoS as rcl_action's defaults: services and feedback
reliable, volatile, keep-last 10; status reliable, transient-local, keep-last 1.

It sends goal (push, budget 5, seed 7), collects its feedback, asks for the
result, waits for SUCCEEDED on the status topic, and prints one JSON line;
then sends goal (reach, budget 0, seed 1) and prints one JSON line. Exits
non-zero with a message on stderr on any timeout.
"""

import argparse
import json
import os
import sys
import time
from dataclasses import dataclass

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float64, int8, int64, sequence, uint8, uint64
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from crl_idl import RELIABLE, GoalInfo_, GoalStatus_, GoalStatusArray_, Time_, UUID_, take

ACTION = "/crl/learner/train_task"
STATUS_QOS = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.TransientLocal, Policy.History.KeepLast(1))
SUCCEEDED = 4


@dataclass
class TrainTask_Goal_(IdlStruct, typename="crl_msgs::action::dds_::TrainTask_Goal_"):
    task: str
    budget_steps: uint64
    seed: uint64


@dataclass
class TrainTask_Result_(IdlStruct, typename="crl_msgs::action::dds_::TrainTask_Result_"):
    ok: bool
    message: str
    steps: uint64
    final_success_rate: float64
    steps_per_sec: float64
    online_transfer_id: str
    distill_transfer_id: str


@dataclass
class TrainTask_Feedback_(IdlStruct, typename="crl_msgs::action::dds_::TrainTask_Feedback_"):
    steps: uint64
    steps_per_sec: float64
    success_rate: float64
    episodic_return: float64


@dataclass
class TrainTask_SendGoal_Request_(IdlStruct, typename="crl_msgs::action::dds_::TrainTask_SendGoal_Request_"):
    # rmw_cyclonedds' cdds_request_header_t: client guid, sequence number.
    client_guid: uint64
    sequence: int64
    goal_id: UUID_
    goal: TrainTask_Goal_


@dataclass
class TrainTask_SendGoal_Response_(IdlStruct, typename="crl_msgs::action::dds_::TrainTask_SendGoal_Response_"):
    client_guid: uint64
    sequence: int64
    accepted: bool
    stamp: Time_


@dataclass
class TrainTask_GetResult_Request_(IdlStruct, typename="crl_msgs::action::dds_::TrainTask_GetResult_Request_"):
    client_guid: uint64
    sequence: int64
    goal_id: UUID_


@dataclass
class TrainTask_GetResult_Response_(IdlStruct, typename="crl_msgs::action::dds_::TrainTask_GetResult_Response_"):
    client_guid: uint64
    sequence: int64
    status: int8
    result: TrainTask_Result_


@dataclass
class TrainTask_FeedbackMessage_(IdlStruct, typename="crl_msgs::action::dds_::TrainTask_FeedbackMessage_"):
    goal_id: UUID_
    feedback: TrainTask_Feedback_


def emit(obj):
    print(json.dumps(obj), flush=True)


def fail(msg):
    print(f"action_peer: {msg}", file=sys.stderr, flush=True)
    sys.exit(1)


def part(p: str) -> str:
    return f"{ACTION}/_action/{p}"


class Service:
    """One action service as an rmw_cyclonedds client: rq/..Request, rr/..Reply."""

    def __init__(self, dp, name, req_t, resp_t, guid):
        self.name = name
        self.req_t = req_t
        self.writer = DataWriter(dp, Topic(dp, f"rq{part(name)}Request", req_t), qos=RELIABLE)
        self.reader = DataReader(dp, Topic(dp, f"rr{part(name)}Reply", resp_t), qos=RELIABLE)
        self.guid = guid
        self.seq = 0

    def matched(self) -> bool:
        return bool(self.writer.get_matched_subscriptions()) and bool(self.reader.get_matched_publications())

    def call(self, timeout: float, resend: float, **fields):
        """Sends one request and waits for its reply. Resends it (same
        fields, new sequence number, answers to any of them accepted) every
        `resend` seconds, in case the server had not matched our reply
        reader yet when it answered."""
        seqs = set()
        end = time.time() + timeout
        next_send = 0.0
        while time.time() < end:
            if time.time() >= next_send:
                self.seq += 1
                seqs.add(self.seq)
                self.writer.write(self.req_t(client_guid=self.guid, sequence=self.seq, **fields))
                next_send = time.time() + resend
            for r in take(self.reader):
                if r.client_guid == self.guid and r.sequence in seqs:
                    return r, len(seqs)
            time.sleep(0.005)
        fail(f"{self.name}: no reply in {timeout} s ({len(seqs)} requests sent)")


def wait_matched(what, cond, timeout):
    end = time.time() + timeout
    while time.time() < end:
        if cond():
            return
        time.sleep(0.02)
    fail(f"{what}: no match in {timeout} s")


def result_json(r: TrainTask_Result_):
    return dict(
        ok=r.ok, message=r.message, steps=r.steps, final_success_rate=r.final_success_rate,
        steps_per_sec=r.steps_per_sec, online_transfer_id=r.online_transfer_id, distill_transfer_id=r.distill_transfer_id,
    )


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--timeout", type=float, default=20.0)
    a = ap.parse_args()
    timeout = a.timeout
    dp = DomainParticipant(a.domain)
    guid = int.from_bytes(os.urandom(8), "little")
    send_goal = Service(dp, "send_goal", TrainTask_SendGoal_Request_, TrainTask_SendGoal_Response_, guid)
    get_result = Service(dp, "get_result", TrainTask_GetResult_Request_, TrainTask_GetResult_Response_, guid)
    feedback = DataReader(dp, Topic(dp, f"rt{part('feedback')}", TrainTask_FeedbackMessage_), qos=RELIABLE)
    status = DataReader(dp, Topic(dp, f"rt{part('status')}", GoalStatusArray_), qos=STATUS_QOS)

    # As rclpy's wait_for_server: both services, feedback and status matched.
    wait_matched("send_goal", send_goal.matched, timeout)
    wait_matched("get_result", get_result.matched, timeout)
    wait_matched("feedback", lambda: bool(feedback.get_matched_publications()), timeout)
    wait_matched("status", lambda: bool(status.get_matched_publications()), timeout)
    t_matched = time.time()
    # Let the server's side of the matches (our readers) settle too.
    time.sleep(0.5)

    # (a) An accepted goal.
    goal_id = os.urandom(16)
    gid = UUID_(uuid=list(goal_id))
    resp, sends = send_goal.call(
        timeout, 2.0, goal_id=gid, goal=TrainTask_Goal_(task="push", budget_steps=5, seed=7)
    )
    if not resp.accepted:
        emit(dict(goal_id=goal_id.hex(), accepted=False))
        fail("goal (push, 5, 7) rejected")
    steps, others, fb_json = [], 0, []
    end = time.time() + timeout
    while time.time() < end and 5 not in steps:
        for m in take(feedback):
            if bytes(m.goal_id.uuid) == goal_id:
                f = m.feedback
                steps.append(f.steps)
                fb_json.append(dict(steps=f.steps, steps_per_sec=f.steps_per_sec, success_rate=f.success_rate,
                                    episodic_return=f.episodic_return))
            else:
                others += 1
        time.sleep(0.005)
    if 5 not in steps:
        fail(f"feedback: step 5 not received in {timeout} s (got {steps})")
    res, _ = get_result.call(timeout, 2.0, goal_id=gid)
    # The final status on the status topic (transient-local, keep-last 1).
    final_status, status_arrays = None, 0
    end = time.time() + timeout
    while time.time() < end and final_status != SUCCEEDED:
        for arr in take(status):
            status_arrays += 1
            for s in arr.status_list:
                if bytes(s.goal_info.goal_id.uuid) == goal_id:
                    final_status = s.status
        time.sleep(0.01)
    if final_status != SUCCEEDED:
        fail(f"status: goal not SUCCEEDED on the status topic in {timeout} s (last {final_status})")
    emit(dict(
        goal_id=goal_id.hex(), accepted=True, stamp=[resp.stamp.sec, resp.stamp.nanosec], goal_sends=sends,
        feedback_steps=steps, feedback=fb_json, other_feedback=others, status=res.status,
        result=result_json(res.result), status_topic=final_status, status_arrays=status_arrays,
        matched_s=round(t_matched - START, 3),
    ))

    # (b) A rejected goal, and get_result for it (unknown to the server: UNKNOWN).
    goal_id = os.urandom(16)
    gid = UUID_(uuid=list(goal_id))
    resp, sends = send_goal.call(
        timeout, 2.0, goal_id=gid, goal=TrainTask_Goal_(task="reach", budget_steps=0, seed=1)
    )
    res, _ = get_result.call(timeout, 2.0, goal_id=gid)
    emit(dict(
        goal_id=goal_id.hex(), accepted=resp.accepted, stamp=[resp.stamp.sec, resp.stamp.nanosec], goal_sends=sends,
        status=res.status, result=result_json(res.result),
    ))
    return 0


START = time.time()

if __name__ == "__main__":
    sys.exit(main())
