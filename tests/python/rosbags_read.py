"""Independent reader for crl rosbag2 directories (Python `rosbags`).

Usage: rosbags_read.py BAG_DIR

Prints a first JSON line with the bag's metadata as rosbags parsed it
(message count, duration, per-topic type, count from metadata.yaml, QoS),
then one JSON line per message: topic, type, timestamp and the message
deserialised by rosbags (types registered from the bag's own definitions)
as plain JSON (numpy arrays become lists).
"""

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore


def plain(value):
    # rosbags decodes ROS 2's `byte` (an octet, 0..255) as int8, ROS 1's
    # meaning; the graph's types have no int8 field, so an int8 is a byte.
    if isinstance(value, np.ndarray):
        return (value.astype(np.uint8) if value.dtype == np.int8 else value).tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if dataclasses.is_dataclass(value):
        # rosbags keeps a type's constants as dataclass fields too; rosidl
        # names fields in lower case and constants in upper case.
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)
                if f.name != "__msgtype__" and not f.name.isupper()}
    return value


def main(path):
    # An empty store: every type must come from the bag's own schemas.
    store = get_typestore(Stores.EMPTY)
    with AnyReader([Path(path)], default_typestore=store) as reader:
        meta = {
            "message_count": reader.message_count,
            "duration": reader.duration,
            "start_time": reader.start_time,
            "topics": {
                c.topic: {
                    "type": c.msgtype,
                    "count": c.msgcount,
                    "qos": [
                        {"history": q.history.name, "depth": q.depth, "reliability": q.reliability.name,
                         "durability": q.durability.name}
                        for q in getattr(c.ext, "offered_qos_profiles", [])
                    ],
                }
                for c in reader.connections
            },
        }
        print(json.dumps(meta))
        for connection, timestamp, rawdata in reader.messages():
            msg = reader.deserialize(rawdata, connection.msgtype)
            print(json.dumps({"topic": connection.topic, "type": connection.msgtype, "log_time": timestamp,
                              "value": plain(msg)}, ensure_ascii=False))


if __name__ == "__main__":
    main(sys.argv[1])
