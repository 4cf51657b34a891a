"""Hand-written IDL types of the node graph for Python Cyclone DDS peers, from
the .msg/.srv files (msgs/ and msgs/deps/), with the DDS names ROS 2 uses:
`pkg::msg::dds_::Type_` type names, `rt/` topics, `rq/<service>Request` and
`rr/<service>Reply` service topics, and rmw_cyclonedds' request header
(`cdds_request_header_t`: client guid u64, sequence number i64) in front of
every request and reply. Nothing here is generated from the Rust code under
test. Shared by ros2_dds_peer.py, mw_driver.py and driver_probe.py.
"""

import time
from dataclasses import dataclass

from cyclonedds.core import Policy, Qos
from cyclonedds.idl import IdlStruct
from cyclonedds.pub import DataWriter
from cyclonedds.internal import InvalidSample
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.idl.types import array, float64, int8, int32, int64, sequence, uint8, uint32, uint64
from cyclonedds.util import duration


@dataclass
class Time_(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Clock_(IdlStruct, typename="rosgraph_msgs::msg::dds_::Clock_"):
    clock: Time_


@dataclass
class Header_(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time_
    frame_id: str


# ROS 2 actions' own types (action_msgs, unique_identifier_msgs), shared by the action peers.
@dataclass
class UUID_(IdlStruct, typename="unique_identifier_msgs::msg::dds_::UUID_"):
    uuid: array[uint8, 16]


@dataclass
class GoalInfo_(IdlStruct, typename="action_msgs::msg::dds_::GoalInfo_"):
    goal_id: UUID_
    stamp: Time_


@dataclass
class GoalStatus_(IdlStruct, typename="action_msgs::msg::dds_::GoalStatus_"):
    goal_info: GoalInfo_
    status: int8


@dataclass
class GoalStatusArray_(IdlStruct, typename="action_msgs::msg::dds_::GoalStatusArray_"):
    status_list: sequence[GoalStatus_]


@dataclass
class Observation_(IdlStruct, typename="crl_msgs::msg::dds_::Observation_"):
    header: Header_
    task: str
    episode: uint32
    step: uint32
    observation: sequence[float64]
    reward: float64
    success: bool
    truncated: bool
    terminated: bool


@dataclass
class Action_(IdlStruct, typename="crl_msgs::msg::dds_::Action_"):
    header: Header_
    episode: uint32
    step: uint32
    action: sequence[float64]
    source: str


@dataclass
class JointState_(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header_
    name: sequence[str]
    position: sequence[float64]
    velocity: sequence[float64]
    effort: sequence[float64]


@dataclass
class Point_(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Quaternion_(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
class Pose_(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point_
    orientation: Quaternion_


@dataclass
class PoseStamped_(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    header: Header_
    pose: Pose_


@dataclass
class SwitchTask_Request_(IdlStruct, typename="crl_msgs::srv::dds_::SwitchTask_Request_"):
    # rmw_cyclonedds' cdds_request_header_t: client guid, sequence number.
    client_guid: uint64
    sequence: int64
    task: str
    goal: sequence[float64]
    reset_networks: bool


@dataclass
class SwitchTask_Response_(IdlStruct, typename="crl_msgs::srv::dds_::SwitchTask_Response_"):
    client_guid: uint64
    sequence: int64
    ok: bool
    message: str
    known_tasks: sequence[str]


@dataclass
class Reset_Request_(IdlStruct, typename="crl_msgs::srv::dds_::Reset_Request_"):
    client_guid: uint64
    sequence: int64
    seed: uint32


@dataclass
class Reset_Response_(IdlStruct, typename="crl_msgs::srv::dds_::Reset_Response_"):
    client_guid: uint64
    sequence: int64
    ok: bool
    message: str
    observation: Observation_


@dataclass
class Engage_Request_(IdlStruct, typename="crl_msgs::srv::dds_::Engage_Request_"):
    client_guid: uint64
    sequence: int64
    driver: str
    engage: bool


@dataclass
class Engage_Response_(IdlStruct, typename="crl_msgs::srv::dds_::Engage_Response_"):
    client_guid: uint64
    sequence: int64
    ok: bool
    message: str
    driver: str


# rmw_qos_profile_default / services default: reliable, volatile, keep-last 10.
RELIABLE = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.Volatile, Policy.History.KeepLast(10))
# rmw_qos_profile_sensor_data: best-effort, volatile, keep-last 5.
SENSOR = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(5))

# The driver's names in the graph's namespace (/crl), DDS-mangled.
NAMESPACE = "/crl"
OBSERVATION = "rt/crl/sim/observation"
ACTION = "rt/crl/sim/action"
JOINT_STATES = "rt/joint_states"
CLOCK = "rt/clock"
EE_POSE = "rt/crl/sim/ee_pose"
SERVICES = {  # name -> (request type, response type)
    "/crl/sim/switch_task": (SwitchTask_Request_, SwitchTask_Response_),
    "/crl/sim/reset": (Reset_Request_, Reset_Response_),
    "/crl/sim/engage": (Engage_Request_, Engage_Response_),
}


def request_topic(service: str) -> str:
    return f"rq{service}Request"


def reply_topic(service: str) -> str:
    return f"rr{service}Reply"


def take(reader, n: int = 16) -> list:
    """reader.take(n) without the invalid samples (instance disposed or
    unregistered: a writer went away)."""
    return [s for s in reader.take(n) if not isinstance(s, InvalidSample)]


def now_stamp() -> Time_:
    t = time.time_ns()
    return Time_(sec=t // 1_000_000_000, nanosec=t % 1_000_000_000)


class ServiceServer:
    """A service server as rmw_cyclonedds does it: requests on rq/..Request, the
    reply on rr/..Reply carrying the request's client guid and sequence number."""

    def __init__(self, dp, service: str, handler):
        req_t, resp_t = SERVICES[service]
        self.resp_t = resp_t
        self.handler = handler
        self.reader = DataReader(dp, Topic(dp, request_topic(service), req_t), qos=RELIABLE)
        self.writer = DataWriter(dp, Topic(dp, reply_topic(service), resp_t), qos=RELIABLE)

    def poll(self) -> int:
        n = 0
        for req in take(self.reader):
            fields = self.handler(req)
            self.writer.write(self.resp_t(client_guid=req.client_guid, sequence=req.sequence, **fields))
            n += 1
        return n


class ServiceClient:
    """A service client with the rmw_cyclonedds request header. `call` waits for
    the server's request reader and reply writer to match before it sends, and
    sends once (no resend: a service with side effects runs exactly once)."""

    _next_guid = 0x5EED_0000_0000_0001

    def __init__(self, dp, service: str, types=None):
        req_t, resp_t = types or SERVICES[service]
        self.service = service
        self.req_t = req_t
        self.writer = DataWriter(dp, Topic(dp, request_topic(service), req_t), qos=RELIABLE)
        self.reader = DataReader(dp, Topic(dp, reply_topic(service), resp_t), qos=RELIABLE)
        self.guid = ServiceClient._next_guid
        ServiceClient._next_guid += 1
        self.seq = 0

    def wait_for_service(self, timeout: float) -> bool:
        end = time.time() + timeout
        while time.time() < end:
            if self.writer.get_matched_subscriptions() and self.reader.get_matched_publications():
                time.sleep(0.2)  # let the server's side of the match settle too
                return True
            time.sleep(0.02)
        return False

    def call(self, timeout: float = 10.0, **fields):
        if not self.wait_for_service(timeout):
            raise TimeoutError(f"{self.service}: no server")
        self.seq += 1
        self.writer.write(self.req_t(client_guid=self.guid, sequence=self.seq, **fields))
        end = time.time() + timeout
        while time.time() < end:
            for r in take(self.reader):
                if r.client_guid == self.guid and r.sequence == self.seq:
                    return r
            time.sleep(0.005)
        raise TimeoutError(f"{self.service}: no reply in {timeout} s")
