"""A fake arm for tests/arm_adapter.rs: what a real arm's ROS 2 stack shows a
driver, on Python Cyclone DDS with hand-written types (nothing generated
from the Rust code under test), kinematic and deterministic:

- MoveIt Servo's input: subscribes rt/servo_node/delta_twist_cmds
  (geometry_msgs/TwistStamped, reliable) and integrates the newest twist's
  linear velocity every 2 ms; a twist older than 0.1 s counts as zero
  (Servo's incoming_command_timeout);
- robot_state_publisher: rt/tf (tf2_msgs/TFMessage) base_link -> flange every
  10 ms, and rt/tf_static flange -> tool0 (0.1 m along z, transient-local)
  once, so the adapter must compose a chain;
- joint_state_broadcaster: rt/joint_states (x, y, z of the flange and the two
  finger joints, each half the gap) every 10 ms;
- ros2_controllers' GripperActionController: the control_msgs/action/
  GripperCommand action at /gripper_controller/gripper_cmd (send_goal,
  get_result, cancel_goal, feedback, status as rmw_cyclonedds puts them on
  the wire); the gap moves to the goal at 0.2 m/s.

  fake_arm.py --domain D [--start X Y Z] [--timeout S]

Prints {"ready": true} once serving, and on stdin closing (or at --timeout)
one JSON line: twists received, the largest commanded speed, the end
effector's final position and the box it stayed in, the gripper goals.
"""

import argparse
import json
import math
import sys
import threading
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

from crl_idl import (
    RELIABLE, SENSOR, GoalInfo_, GoalStatus_, GoalStatusArray_, Header_, JointState_, Quaternion_, Time_, UUID_,
    now_stamp, take,
)

TOOL_OFFSET = 0.1  # flange -> tool0 along z (m)
COMMAND_TIMEOUT = 0.1  # MoveIt Servo's incoming_command_timeout (s)
GRIPPER_SPEED = 0.2  # m/s
ACTION = "/gripper_controller/gripper_cmd"
TF_QOS = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.Volatile, Policy.History.KeepLast(100))
TF_STATIC_QOS = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.TransientLocal, Policy.History.KeepLast(100))
STATUS_QOS = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.TransientLocal, Policy.History.KeepLast(1))


@dataclass
class Vector3_(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Twist_(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3_
    angular: Vector3_


@dataclass
class TwistStamped_(IdlStruct, typename="geometry_msgs::msg::dds_::TwistStamped_"):
    header: Header_
    twist: Twist_


@dataclass
class Transform_(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3_
    rotation: Quaternion_


@dataclass
class TransformStamped_(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header_
    child_frame_id: str
    transform: Transform_


@dataclass
class TFMessage_(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: sequence[TransformStamped_]


@dataclass
class GripperCommand_(IdlStruct, typename="control_msgs::msg::dds_::GripperCommand_"):
    position: float64
    max_effort: float64


@dataclass
class GripperCommand_Goal_(IdlStruct, typename="control_msgs::action::dds_::GripperCommand_Goal_"):
    command: GripperCommand_


@dataclass
class GripperCommand_Result_(IdlStruct, typename="control_msgs::action::dds_::GripperCommand_Result_"):
    position: float64
    effort: float64
    stalled: bool
    reached_goal: bool


@dataclass
class GripperCommand_Feedback_(IdlStruct, typename="control_msgs::action::dds_::GripperCommand_Feedback_"):
    position: float64
    effort: float64
    stalled: bool
    reached_goal: bool


@dataclass
class SendGoal_Request_(IdlStruct, typename="control_msgs::action::dds_::GripperCommand_SendGoal_Request_"):
    client_guid: uint64
    sequence: int64
    goal_id: UUID_
    goal: GripperCommand_Goal_


@dataclass
class SendGoal_Response_(IdlStruct, typename="control_msgs::action::dds_::GripperCommand_SendGoal_Response_"):
    client_guid: uint64
    sequence: int64
    accepted: bool
    stamp: Time_


@dataclass
class GetResult_Request_(IdlStruct, typename="control_msgs::action::dds_::GripperCommand_GetResult_Request_"):
    client_guid: uint64
    sequence: int64
    goal_id: UUID_


@dataclass
class GetResult_Response_(IdlStruct, typename="control_msgs::action::dds_::GripperCommand_GetResult_Response_"):
    client_guid: uint64
    sequence: int64
    status: int8
    result: GripperCommand_Result_


@dataclass
class CancelGoal_Request_(IdlStruct, typename="action_msgs::srv::dds_::CancelGoal_Request_"):
    client_guid: uint64
    sequence: int64
    goal_info: GoalInfo_


@dataclass
class CancelGoal_Response_(IdlStruct, typename="action_msgs::srv::dds_::CancelGoal_Response_"):
    client_guid: uint64
    sequence: int64
    return_code: int8
    goals_canceling: sequence[GoalInfo_]


@dataclass
class FeedbackMessage_(IdlStruct, typename="control_msgs::action::dds_::GripperCommand_FeedbackMessage_"):
    goal_id: UUID_
    feedback: GripperCommand_Feedback_


SUCCEEDED = 4


class Server:
    """One service of the action, as rmw_cyclonedds serves it."""

    def __init__(self, dp, name, req_t, resp_t, handler):
        base = f"{ACTION}/_action/{name}"
        self.resp_t, self.handler = resp_t, handler
        self.reader = DataReader(dp, Topic(dp, f"rq{base}Request", req_t), qos=RELIABLE)
        self.writer = DataWriter(dp, Topic(dp, f"rr{base}Reply", resp_t), qos=RELIABLE)

    def poll(self):
        for req in take(self.reader):
            self.writer.write(self.resp_t(client_guid=req.client_guid, sequence=req.sequence, **self.handler(req)))


def identity():
    return Quaternion_(x=0.0, y=0.0, z=0.0, w=1.0)


class FakeArm:
    def __init__(self, dp, start):
        self.p = list(start)  # flange position (m)
        self.v = [0.0, 0.0, 0.0]
        self.v_at = 0.0
        self.gap = 0.08
        self.gap_goal = 0.08
        self.twists = 0
        self.max_speed = 0.0
        self.lo = list(self.p)
        self.hi = list(self.p)
        self.goals = []
        self.lock = threading.Lock()
        self.twist_r = DataReader(dp, Topic(dp, "rt/servo_node/delta_twist_cmds", TwistStamped_), qos=RELIABLE)
        self.tf_w = DataWriter(dp, Topic(dp, "rt/tf", TFMessage_), qos=TF_QOS)
        self.tf_static_w = DataWriter(dp, Topic(dp, "rt/tf_static", TFMessage_), qos=TF_STATIC_QOS)
        self.joints_w = DataWriter(dp, Topic(dp, "rt/joint_states", JointState_), qos=SENSOR)
        self.feedback_w = DataWriter(dp, Topic(dp, f"rt{ACTION}/_action/feedback", FeedbackMessage_), qos=RELIABLE)
        self.status_w = DataWriter(dp, Topic(dp, f"rt{ACTION}/_action/status", GoalStatusArray_), qos=STATUS_QOS)
        self.servers = [
            Server(dp, "send_goal", SendGoal_Request_, SendGoal_Response_, self.on_goal),
            Server(dp, "get_result", GetResult_Request_, GetResult_Response_, self.on_result),
            Server(dp, "cancel_goal", CancelGoal_Request_, CancelGoal_Response_, self.on_cancel),
        ]
        self.tf_static_w.write(TFMessage_(transforms=[TransformStamped_(
            header=Header_(stamp=now_stamp(), frame_id="flange"), child_frame_id="tool0",
            transform=Transform_(translation=Vector3_(x=0.0, y=0.0, z=TOOL_OFFSET), rotation=identity()),
        )]))

    def result(self):
        return GripperCommand_Result_(position=self.gap, effort=0.0, stalled=False, reached_goal=abs(self.gap - self.gap_goal) < 1e-6)

    def on_goal(self, req):
        with self.lock:
            self.gap_goal = min(max(req.goal.command.position, 0.0), 0.08)
            self.goals.append(round(req.goal.command.position, 6))
        stamp = now_stamp()
        info = GoalInfo_(goal_id=req.goal_id, stamp=stamp)
        self.status_w.write(GoalStatusArray_(status_list=[GoalStatus_(goal_info=info, status=SUCCEEDED)]))
        return dict(accepted=True, stamp=stamp)

    def on_result(self, req):
        with self.lock:
            return dict(status=SUCCEEDED, result=self.result())

    def on_cancel(self, req):
        return dict(return_code=0, goals_canceling=[])

    def tick(self, dt):
        for t in take(self.twist_r, 64):
            l = t.twist.linear
            self.v = [l.x, l.y, l.z]
            self.v_at = time.time()
            self.twists += 1
            self.max_speed = max(self.max_speed, math.sqrt(l.x * l.x + l.y * l.y + l.z * l.z))
        with self.lock:
            v = self.v if time.time() - self.v_at <= COMMAND_TIMEOUT else [0.0, 0.0, 0.0]
            for k in range(3):
                self.p[k] += v[k] * dt
                self.lo[k] = min(self.lo[k], self.p[k] + (TOOL_OFFSET if k == 2 else 0.0))
                self.hi[k] = max(self.hi[k], self.p[k] + (TOOL_OFFSET if k == 2 else 0.0))
            step = GRIPPER_SPEED * dt
            self.gap += max(-step, min(step, self.gap_goal - self.gap))

    def publish(self):
        stamp = now_stamp()
        with self.lock:
            p, gap = list(self.p), self.gap
        self.tf_w.write(TFMessage_(transforms=[TransformStamped_(
            header=Header_(stamp=stamp, frame_id="base_link"), child_frame_id="flange",
            transform=Transform_(translation=Vector3_(x=p[0], y=p[1], z=p[2]), rotation=identity()),
        )]))
        self.joints_w.write(JointState_(
            header=Header_(stamp=stamp, frame_id=""), name=["x", "y", "z", "finger_left", "finger_right"],
            position=[p[0], p[1], p[2], gap / 2, gap / 2], velocity=[], effort=[],
        ))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--start", type=float, nargs=3, default=[0.1, 0.5, 0.25], help="tool0 at start (m)")
    ap.add_argument("--timeout", type=float, default=120.0)
    a = ap.parse_args()
    dp = DomainParticipant(a.domain)
    start = [a.start[0], a.start[1], a.start[2] - TOOL_OFFSET]
    arm = FakeArm(dp, start)
    stop = threading.Event()
    threading.Thread(target=lambda: (sys.stdin.read(), stop.set()), daemon=True).start()
    print(json.dumps(dict(ready=True)), flush=True)
    end = time.time() + a.timeout
    last, last_pub = time.time(), 0.0
    while not stop.is_set() and time.time() < end:
        now = time.time()
        arm.tick(now - last)
        last = now
        for s in arm.servers:
            s.poll()
        if now - last_pub >= 0.01:
            arm.publish()
            last_pub = now
        time.sleep(0.002)
    tool = [arm.p[0], arm.p[1], arm.p[2] + TOOL_OFFSET]
    print(json.dumps(dict(
        twists=arm.twists, max_speed=arm.max_speed, tool0=tool, lo=arm.lo, hi=arm.hi,
        gap=arm.gap, goals=arm.goals,
    )), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
