"""Uses a node's parameter services from an independent Python Cyclone DDS
peer shaped like rmw_cyclonedds (hand-written rcl_interfaces types below),
as `ros2 param list/get/describe/set` does over rmw_cyclonedds. Run against
the policy node (`deterministic` settable, the rest read-only). Prints one
JSON line with what it saw, or exits 1 with the first broken promise:

  list_parameters: the names; get_parameters / get_parameter_types of a few;
  get_parameters with an undeclared name: no values (as rclcpp);
  describe_parameters: types and read_only;
  set_parameters: deterministic=false ok; obs_dim (read-only), an undeclared
  name and deterministic="yes" (wrong type) refused with reasons;
  set_parameters_atomically [deterministic=true, obs_dim=5]: refused, nothing set;
  /parameter_events: the one change, from this node.
"""

import argparse
import json
import sys
import time
import types
from dataclasses import dataclass, field

from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int64, sequence, uint8, uint64
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

import crl_idl as idl

NOT_SET, BOOL, INTEGER, DOUBLE, STRING = 0, 1, 2, 3, 4


@dataclass
class ParameterValue_(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterValue_"):
    type: uint8
    bool_value: bool = False
    integer_value: int64 = 0
    double_value: float64 = 0.0
    string_value: str = ""
    byte_array_value: sequence[uint8] = field(default_factory=list)
    bool_array_value: sequence[bool] = field(default_factory=list)
    integer_array_value: sequence[int64] = field(default_factory=list)
    double_array_value: sequence[float64] = field(default_factory=list)
    string_array_value: sequence[str] = field(default_factory=list)


@dataclass
class Parameter_(IdlStruct, typename="rcl_interfaces::msg::dds_::Parameter_"):
    name: str
    value: ParameterValue_


@dataclass
class FloatingPointRange_(IdlStruct, typename="rcl_interfaces::msg::dds_::FloatingPointRange_"):
    from_value: float64
    to_value: float64
    step: float64


@dataclass
class IntegerRange_(IdlStruct, typename="rcl_interfaces::msg::dds_::IntegerRange_"):
    from_value: int64
    to_value: int64
    step: uint64


@dataclass
class ParameterDescriptor_(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterDescriptor_"):
    name: str
    type: uint8
    description: str
    additional_constraints: str
    read_only: bool
    dynamic_typing: bool
    floating_point_range: sequence[FloatingPointRange_, 1]
    integer_range: sequence[IntegerRange_, 1]


@dataclass
class SetParametersResult_(IdlStruct, typename="rcl_interfaces::msg::dds_::SetParametersResult_"):
    successful: bool
    reason: str


@dataclass
class ListParametersResult_(IdlStruct, typename="rcl_interfaces::msg::dds_::ListParametersResult_"):
    names: sequence[str]
    prefixes: sequence[str]


@dataclass
class ParameterEvent_(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterEvent_"):
    stamp: idl.Time_
    node: str
    new_parameters: sequence[Parameter_]
    changed_parameters: sequence[Parameter_]
    deleted_parameters: sequence[Parameter_]


def service(name, request_fields, response_fields):
    """The request/response pair of rcl_interfaces/srv/<name>, each with
    rmw_cyclonedds' request header in front."""
    def make(suffix, fields):
        def body(ns):
            ns["__annotations__"] = {"client_guid": uint64, "sequence": int64, **fields}
        cls = types.new_class(f"{name}_{suffix}_", (IdlStruct,),
                              {"typename": f"rcl_interfaces::srv::dds_::{name}_{suffix}_"}, body)
        return dataclass(cls)
    return make("Request", request_fields), make("Response", response_fields)


LIST = service("ListParameters", {"prefixes": sequence[str], "depth": uint64}, {"result": ListParametersResult_})
GET = service("GetParameters", {"names": sequence[str]}, {"values": sequence[ParameterValue_]})
TYPES = service("GetParameterTypes", {"names": sequence[str]}, {"types": sequence[uint8]})
SET = service("SetParameters", {"parameters": sequence[Parameter_]}, {"results": sequence[SetParametersResult_]})
ATOMIC = service("SetParametersAtomically", {"parameters": sequence[Parameter_]}, {"result": SetParametersResult_})
DESCRIBE = service("DescribeParameters", {"names": sequence[str]}, {"descriptors": sequence[ParameterDescriptor_]})


class Broken(Exception):
    pass


def check(cond, what):
    if not cond:
        raise Broken(what)


def plain(v: ParameterValue_):
    return {BOOL: v.bool_value, INTEGER: v.integer_value, DOUBLE: v.double_value,
            STRING: v.string_value}.get(v.type, None if v.type == NOT_SET else "array")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--node", default="/crl/policy")
    ap.add_argument("--timeout", type=float, default=20.0)
    a = ap.parse_args()
    dp = DomainParticipant(a.domain)
    n = a.node
    list_ = idl.ServiceClient(dp, f"{n}/list_parameters", LIST)
    get = idl.ServiceClient(dp, f"{n}/get_parameters", GET)
    get_types = idl.ServiceClient(dp, f"{n}/get_parameter_types", TYPES)
    set_ = idl.ServiceClient(dp, f"{n}/set_parameters", SET)
    atomic = idl.ServiceClient(dp, f"{n}/set_parameters_atomically", ATOMIC)
    describe = idl.ServiceClient(dp, f"{n}/describe_parameters", DESCRIBE)
    events_r = DataReader(dp, Topic(dp, "rt/parameter_events", ParameterEvent_), qos=idl.RELIABLE)
    out = {}
    try:
        end = time.time() + a.timeout
        while not events_r.get_matched_publications() and time.time() < end:
            time.sleep(0.02)
        check(time.time() < end, "/parameter_events did not match")
        time.sleep(0.3)
        out["names"] = list(list_.call(a.timeout, prefixes=[], depth=0).result.names)
        names = ["policy", "obs_dim", "deterministic"]
        out["values"] = [plain(v) for v in get.call(a.timeout, names=names).values]
        out["types"] = list(get_types.call(a.timeout, names=names).types)
        out["get_undeclared"] = len(get.call(a.timeout, names=["deterministic", "no_such"]).values)
        out["read_only"] = {d.name: d.read_only for d in describe.call(a.timeout, names=names).descriptors}

        def one(name, value):
            r = set_.call(a.timeout, parameters=[Parameter_(name=name, value=value)]).results
            check(len(r) == 1, f"set {name}: {len(r)} results")
            return {"ok": r[0].successful, "reason": r[0].reason}

        out["set_deterministic"] = one("deterministic", ParameterValue_(type=BOOL, bool_value=False))
        out["set_read_only"] = one("obs_dim", ParameterValue_(type=INTEGER, integer_value=5))
        out["set_undeclared"] = one("no_such", ParameterValue_(type=BOOL, bool_value=True))
        out["set_wrong_type"] = one("deterministic", ParameterValue_(type=STRING, string_value="yes"))
        r = atomic.call(a.timeout, parameters=[
            Parameter_(name="deterministic", value=ParameterValue_(type=BOOL, bool_value=True)),
            Parameter_(name="obs_dim", value=ParameterValue_(type=INTEGER, integer_value=5)),
        ]).result
        out["atomic"] = {"ok": r.successful, "reason": r.reason}
        out["after"] = [plain(v) for v in get.call(a.timeout, names=["deterministic", "obs_dim"]).values]
        time.sleep(0.5)
        out["events"] = [
            {"node": e.node, "changed": [[p.name, plain(p.value)] for p in e.changed_parameters]}
            for e in idl.take(events_r, 64) if e.node == n
        ]
    except (Broken, TimeoutError) as e:
        print(f"param_peer: {e}", file=sys.stderr)
        print(json.dumps(out), file=sys.stderr)
        sys.exit(1)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
