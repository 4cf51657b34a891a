"""REP-2011 type hashes from rosbags, an independent implementation, for the
types named in the JSON file given ( [{"name": "pkg/msg/T", "definition": "..."}]):

  jazzy: the hash of ROS 2 Jazzy's own definition of the type (rosbags ships
         Jazzy's interfaces), null for a type Jazzy does not have;
  from_definition: the hash rosbags computes from the definition given (the
         full ros2msg text with nested `MSG:` sections, as MCAP stores it).

Prints one JSON object {name: {"jazzy": ..., "from_definition": ...}}. The
oracle checks itself first: std_msgs/msg/String must hash to the value ROS 2
Jazzy publishes for it.
"""

import json
import sys

from rosbags.typesys import Stores, get_typestore, get_types_from_msg

STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"


def main():
    jazzy = get_typestore(Stores.ROS2_JAZZY)
    got = jazzy.hash_rihs01("std_msgs/msg/String")
    if got != STRING_HASH:
        sys.exit(f"rosbags' std_msgs/msg/String hash {got} is not ROS 2's {STRING_HASH}")
    out = {}
    with open(sys.argv[1]) as f:
        types = json.load(f)
    for t in types:
        name = t["name"]
        store = get_typestore(Stores.EMPTY)
        store.register(get_types_from_msg(t["definition"], name))
        out[name] = {
            "jazzy": jazzy.hash_rihs01(name) if name in jazzy.fielddefs else None,
            "from_definition": store.hash_rihs01(name),
        }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
