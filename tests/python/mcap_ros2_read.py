"""Independent reader for crl MCAP recordings (Python `mcap` + `mcap-ros2-support`).

Usage: mcap_ros2_read.py FILE [--stream]

Prints one JSON line per message: topic, schema name, log/publish time,
sequence, sha256 of the raw CDR, and the message decoded by mcap-ros2-support
as plain JSON (bytes become lists of ints). Without --stream it uses the
indexed reader (needs the summary) in log-time order; with --stream it reads
records front to back and stops cleanly at a truncated tail, printing a last
line {"end": "..."} describing where reading stopped.
"""

import hashlib
import json
import sys

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory


def plain(value):
    """A decoded ROS message as JSON-ready data."""
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if hasattr(value, "__slots__"):
        return {k: plain(getattr(value, k)) for k in value.__slots__}
    return value


def line(schema, channel, message, decoded):
    return json.dumps(
        {
            "topic": channel.topic,
            "type": schema.name if schema else "",
            "log_time": message.log_time,
            "publish_time": message.publish_time,
            "sequence": message.sequence,
            "sha256": hashlib.sha256(message.data).hexdigest(),
            "qos": channel.metadata.get("offered_qos_profiles", ""),
            "value": plain(decoded),
        },
        ensure_ascii=False,
    )


def indexed(path):
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        if summary is None or summary.statistics is None:
            raise SystemExit("no summary/statistics in " + path)
        print(json.dumps({"profile": header.profile, "message_count": summary.statistics.message_count,
                          "chunk_count": summary.statistics.chunk_count}))
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            print(line(schema, channel, message, decoded))


def stream(path):
    factory = DecoderFactory()
    schemas, channels, decoders = {}, {}, {}
    end = "eof"
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    channel = channels[record.channel_id]
                    schema = schemas[channel.schema_id]
                    if schema.id not in decoders:
                        decoders[schema.id] = factory.decoder_for(channel.message_encoding, schema)
                    print(line(schema, channel, record, decoders[schema.id](record.data)))
        except (McapError, EOFError, ValueError) as e:  # a truncated tail ends the stream
            end = f"{type(e).__name__}: {e}"
    print(json.dumps({"end": end}))


if __name__ == "__main__":
    if "--stream" in sys.argv[2:]:
        stream(sys.argv[1])
    else:
        indexed(sys.argv[1])
