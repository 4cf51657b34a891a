"""An independent ROS 2 peer over Python Cyclone DDS (PyPI `cyclonedds`), for
the transport interop tests. Its IDL types (crl_idl.py) are written by hand from the
.msg/.srv files, with the DDS names ROS 2 uses (`rt/` topics, `rq/`/`rr/`
service topics, `pkg::msg::dds_::Type_` type names, rmw_cyclonedds' 16-byte
request header), so nothing is generated from the Rust code under test.

Modes (all take --domain, print JSON lines on stdout):
  recv-observation   wait for one crl_msgs/Observation on rt/crl/sim/observation
  send-observation   publish a known Observation every 100 ms until killed
  call-switch-task   call rq/crl/sim/switch_taskRequest, print the response
  send-malformed     publish undecodable samples on rt/crl/sim/observation
                     until stdin is closed
"""

import argparse
import json
import sys
import threading
import time
from dataclasses import dataclass

from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, uint8
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from crl_idl import RELIABLE, Header_, Observation_, SwitchTask_Request_, SwitchTask_Response_, Time_


@dataclass
class BadObservation_(IdlStruct, typename="crl_msgs::msg::dds_::Observation_"):
    # Same DDS type name, wrong layout: stamp (8 bytes), then a frame_id
    # string length of ~4 GB that the payload cannot hold.
    blob: array[uint8, 12]


KNOWN = dict(task="push", episode=3, step=17, observation=[0.25 * i for i in range(39)], reward=-1.5, success=True, truncated=False, terminated=False)


def emit(obj):
    print(json.dumps(obj), flush=True)


def obs_to_json(s):
    return dict(
        stamp=[s.header.stamp.sec, s.header.stamp.nanosec], frame_id=s.header.frame_id, task=s.task, episode=s.episode,
        step=s.step, observation=list(s.observation), reward=s.reward, success=s.success, truncated=s.truncated,
        terminated=s.terminated,
    )


def recv_observation(dp, timeout):
    reader = DataReader(dp, Topic(dp, "rt/crl/sim/observation", Observation_), qos=RELIABLE)
    end = time.time() + timeout
    while time.time() < end:
        for s in reader.take(10):
            emit(obs_to_json(s))
            return 0
        time.sleep(0.01)
    print("no observation received", file=sys.stderr)
    return 1


def send_observation(dp, timeout):
    writer = DataWriter(dp, Topic(dp, "rt/crl/sim/observation", Observation_), qos=RELIABLE)
    end = time.time() + timeout
    n = 0
    while time.time() < end:
        writer.write(Observation_(header=Header_(stamp=Time_(sec=12, nanosec=345), frame_id="world"), **KNOWN))
        n += 1
        time.sleep(0.1)
    emit(dict(sent=n))
    return 0


def call_switch_task(dp, timeout):
    writer = DataWriter(dp, Topic(dp, "rq/crl/sim/switch_taskRequest", SwitchTask_Request_), qos=RELIABLE)
    reader = DataReader(dp, Topic(dp, "rr/crl/sim/switch_taskReply", SwitchTask_Response_), qos=RELIABLE)
    guid = 0x0123456789ABCDEF
    end = time.time() + timeout
    seq = 0
    while time.time() < end:
        seq += 1
        writer.write(SwitchTask_Request_(client_guid=guid, sequence=seq, task="reach", goal=[0.1, -0.2, 0.3], reset_networks=True))
        wait_until = time.time() + 0.5
        while time.time() < wait_until:
            for r in reader.take(10):
                if r.client_guid == guid and r.sequence == seq:
                    emit(dict(ok=r.ok, message=r.message, known_tasks=list(r.known_tasks), sequence=r.sequence))
                    return 0
            time.sleep(0.01)
    print("no response", file=sys.stderr)
    return 1


def send_malformed(dp, timeout):
    writer = DataWriter(dp, Topic(dp, "rt/crl/sim/observation", BadObservation_), qos=RELIABLE)
    # Keep writing until the test, having counted enough of them, closes stdin.
    stop = threading.Event()
    threading.Thread(target=lambda: (sys.stdin.read(), stop.set()), daemon=True).start()
    end = time.time() + timeout
    n = 0
    while time.time() < end and not stop.is_set():
        writer.write(BadObservation_(blob=[0, 0, 0, 0, 0, 0, 0, 0, 0xF0, 0xFF, 0xFF, 0xFF]))
        n += 1
        time.sleep(0.05)
    emit(dict(sent=n))
    return 0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("mode", choices=["recv-observation", "send-observation", "call-switch-task", "send-malformed"])
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--timeout", type=float, default=30.0)
    a = ap.parse_args()
    dp = DomainParticipant(a.domain)
    if a.mode == "recv-observation":
        return recv_observation(dp, a.timeout)
    if a.mode == "send-observation":
        return send_observation(dp, a.timeout)
    if a.mode == "call-switch-task":
        return call_switch_task(dp, a.timeout)
    return send_malformed(dp, a.timeout)


if __name__ == "__main__":
    sys.exit(main())
