"""Independent reader of a phonotaxis recording, with Python's
`mcap` package: prints one JSON object with what it found, for
tests/it/record_mcap_python.rs to compare against the Rust side.

Checks done here: the summary's statistics agree with a full scan, every
JSON message parses and its `timestamp` (where present) equals its log
time, and log times never go backwards on a channel fed by one thread.
"""
import json
import sys

from mcap.reader import make_reader

MONOTONIC = {"/can/rx", "/audio", "/replay/tick", "/control", "/safety"}


def main(path):
    problems = []
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        header = reader.get_header()
        counts = {}
        last = {}
        first_ns, last_ns = None, None
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            topic = channel.topic
            counts[topic] = counts.get(topic, 0) + 1
            t = message.log_time
            first_ns = t if first_ns is None else min(first_ns, t)
            last_ns = t if last_ns is None else max(last_ns, t)
            if topic in MONOTONIC and topic in last and t < last[topic]:
                problems.append(f"{topic}: log time went back at message {counts[topic]}")
            last[topic] = t
            if channel.message_encoding == "json":
                body = json.loads(message.data)
                ts = body.get("timestamp") if isinstance(body, dict) else None
                if ts is not None and ts["sec"] * 1_000_000_000 + ts["nsec"] != t:
                    problems.append(f"{topic}: timestamp != log time")
                if schema is None or schema.encoding != "jsonschema":
                    problems.append(f"{topic}: json without a jsonschema")
    stats = summary.statistics
    per_channel = {
        summary.channels[cid].topic: n for cid, n in stats.channel_message_counts.items()
    }
    if per_channel != counts:
        problems.append(f"statistics {per_channel} != scan {counts}")
    if stats.message_count != sum(counts.values()):
        problems.append("statistics message_count != scan")
    if counts and (stats.message_start_time != first_ns or stats.message_end_time != last_ns):
        problems.append("statistics start/end time != scan")
    out = {
        "library": header.library,
        "schemas": sorted({s.name for s in summary.schemas.values()}),
        "channels": {
            c.topic: {
                "encoding": c.message_encoding,
                "schema": summary.schemas[c.schema_id].name if c.schema_id else "",
            }
            for c in summary.channels.values()
        },
        "counts": counts,
        "problems": problems,
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1])
