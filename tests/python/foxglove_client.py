"""An independent Foxglove WebSocket client for the live view (foxglove_node).

Usage: foxglove_client.py --url ws://HOST:PORT --topics T1,T2 [--count N]

Speaks `foxglove.websocket.v1` with the Python `websockets` library, decodes
each channel's messages from the schema the server advertised (the ros2msg
text) with mcap-ros2-support's CDR decoder, as Foxglove does, and prints one
JSON line: the Server Info, the advertised channels, the first N decoded
messages of each topic with their receive times, the Time messages seen,
and the server's answers to what a read-only server must refuse (no
subprotocol offered, an unknown channel, a reused subscription id, a client
publish, a malformed message).
"""

import argparse
import json
import struct
import sys
import time

from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from mcap_ros2_read import plain

SUBPROTOCOL = "foxglove.websocket.v1"


def next_status(ws, deadline):
    """The next Status message (data messages before it are skipped)."""
    while time.monotonic() < deadline:
        m = ws.recv(timeout=max(0.01, deadline - time.monotonic()))
        if isinstance(m, str):
            j = json.loads(m)
            if j.get("op") == "status":
                return {"level": j["level"], "message": j["message"]}
    return None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--url", required=True)
    ap.add_argument("--topics", required=True)
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--timeout", type=float, default=60.0)
    a = ap.parse_args()
    topics = a.topics.split(",")
    out = {}

    # A client that does not offer the subprotocol is refused in the handshake.
    try:
        with connect(a.url, open_timeout=10):
            out["no_subprotocol"] = "accepted"
    except InvalidStatus as e:
        out["no_subprotocol"] = e.response.status_code

    deadline = time.monotonic() + a.timeout
    with connect(a.url, subprotocols=[SUBPROTOCOL], max_size=None, open_timeout=10) as ws:
        out["subprotocol"] = ws.subprotocol
        info = json.loads(ws.recv(timeout=10))
        out["server_info"] = info
        adv = json.loads(ws.recv(timeout=10))
        assert adv["op"] == "advertise", adv
        out["channels"] = [
            {k: c[k] for k in ("id", "topic", "encoding", "schemaName", "schemaEncoding")} for c in adv["channels"]
        ]
        by_topic = {c["topic"]: c for c in adv["channels"]}
        factory = DecoderFactory()
        decoders, subs = {}, {}
        for i, t in enumerate(topics):
            c = by_topic[t]
            schema = Schema(id=c["id"], name=c["schemaName"], encoding=c["schemaEncoding"], data=c["schema"].encode())
            decoders[i] = (t, factory.decoder_for(c["encoding"], schema))
            subs[t] = i
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": i, "channelId": by_topic[t]["id"]} for t, i in subs.items()]}))

        messages = {t: [] for t in topics}
        receive_times = {t: [] for t in topics}
        times = []
        statuses = []
        while time.monotonic() < deadline and any(len(v) < a.count for v in messages.values()):
            m = ws.recv(timeout=max(0.01, deadline - time.monotonic()))
            if isinstance(m, str):
                statuses.append(json.loads(m))
                continue
            op = m[0]
            if op == 0x01:
                sub, stamp = struct.unpack_from("<IQ", m, 1)
                t, decode = decoders[sub]
                if len(messages[t]) < a.count:
                    messages[t].append(plain(decode(m[13:])))
                    receive_times[t].append(stamp)
            elif op == 0x02:
                (stamp,) = struct.unpack_from("<Q", m, 1)
                times.append(stamp)
        out["messages"] = messages
        out["receive_times"] = receive_times
        out["time_messages"] = times
        out["statuses_while_reading"] = statuses

        # What a read-only server refuses, each answered with a Status error.
        short = time.monotonic() + 10
        known = adv["channels"][0]["id"]
        unknown = max(c["id"] for c in adv["channels"]) + 1000
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 900, "channelId": unknown}]}))
        out["unknown_channel"] = next_status(ws, short)
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 0, "channelId": known}]}))
        out["reused_id"] = next_status(ws, short)
        ws.send(json.dumps({"op": "advertise", "channels": [{"id": 1, "topic": "/crl/sim/action", "encoding": "cdr", "schemaName": "crl_msgs/msg/Action"}]}))
        out["client_advertise"] = next_status(ws, short)
        ws.send(b"\x01\x01\x00\x00\x00" + b"\x00" * 8)
        out["client_publish"] = next_status(ws, short)
        ws.send("{not json")
        out["malformed"] = next_status(ws, short)
        # Unsubscribed, a topic stops arriving.
        ws.send(json.dumps({"op": "unsubscribe", "subscriptionIds": list(subs.values())}))
        time.sleep(0.3)
        late = 0
        quiet = time.monotonic() + 0.5
        while time.monotonic() < quiet:
            try:
                m = ws.recv(timeout=0.1)
            except TimeoutError:
                continue
            if isinstance(m, bytes) and m[0] == 0x01:
                late += 1
        out["after_unsubscribe"] = late
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
