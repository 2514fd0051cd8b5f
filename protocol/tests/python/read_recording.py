#!/usr/bin/env python3
"""Reads a teleop MCAP recording with the third-party `mcap` and `mcap-ros2-support` packages
and checks it against the JSON sidecar written with it (`<recording>.json`, from
`cargo run -p teleop-protocol --example write_sample -- <recording>`).

Checks, for every message: the schema is ros2msg and the encoding cdr; it decodes with
mcap_ros2's DecoderFactory; every field equals the sidecar's value (floats exactly, NaN as
NaN); log and publish times match. Also: counts per topic, through both the indexed (summary)
reader and the streaming reader; the summary's message count; the `teleop` metadata record;
and that mcap_ros2's own encoder re-encodes each decoded message to the recorded bytes.

Exits non-zero on any failure.  Usage: read_recording.py RECORDING [--expected SIDECAR]
"""

import argparse
import json
import math
import sys
from collections import defaultdict

from mcap.reader import NonSeekingReader, SeekingReader
from mcap_ros2.decoder import DecoderFactory

try:  # private API of mcap-ros2-support: used only for the byte-level re-encoding check
    from mcap_ros2._dynamic import serialize_dynamic
except ImportError:  # pragma: no cover
    serialize_dynamic = None


class Checker:
    def __init__(self):
        self.passed = 0
        self.failures = []

    def check(self, ok, what):
        if ok:
            self.passed += 1
        else:
            self.failures.append(what)
            if len(self.failures) <= 20:
                print(f"FAIL: {what}", file=sys.stderr)


def plain(value):
    """A decoded ROS message as plain lists and dicts."""
    if hasattr(value, "__slots__"):
        return {k: plain(getattr(value, k)) for k in value.__slots__}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def same(got, want):
    if isinstance(want, dict):
        return isinstance(got, dict) and got.keys() == want.keys() and all(
            same(got[k], want[k]) for k in want
        )
    if isinstance(want, list):
        return isinstance(got, list) and len(got) == len(want) and all(
            same(g, w) for g, w in zip(got, want)
        )
    if want == "NaN":
        return isinstance(got, float) and math.isnan(got)
    if isinstance(want, float) or isinstance(got, float):
        return float(got) == float(want)
    return got == want


def read_all(reader_cls, path):
    with open(path, "rb") as f:
        reader = reader_cls(f, decoder_factories=[DecoderFactory()])
        out = defaultdict(list)
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            out[channel.topic].append((schema, channel, message, decoded))
        if reader_cls is not SeekingReader:  # a streaming reader answers one query only
            return out, None, None
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        return out, metadata, reader.get_summary()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("recording")
    ap.add_argument("--expected", help="sidecar JSON (default: RECORDING.json)")
    args = ap.parse_args()
    with open(args.expected or args.recording + ".json") as f:
        expected = json.load(f)
    c = Checker()

    indexed, metadata, summary = read_all(SeekingReader, args.recording)
    streamed, _, _ = read_all(NonSeekingReader, args.recording)

    c.check(summary is not None and summary.statistics is not None, "summary with statistics")
    if summary is not None and summary.statistics is not None:
        c.check(summary.statistics.message_count == expected["total"],
                f"summary message_count {summary.statistics.message_count} != {expected['total']}")
    for k, v in expected["metadata"]["teleop"].items():
        c.check(metadata.get("teleop", {}).get(k) == v, f"metadata teleop.{k}")

    for topic, count in expected["counts"].items():
        c.check(len(indexed.get(topic, [])) == count,
                f"{topic}: {len(indexed.get(topic, []))} messages (indexed reader), expected {count}")
        c.check(len(streamed.get(topic, [])) == count,
                f"{topic}: {len(streamed.get(topic, []))} messages (streaming reader), expected {count}")
    c.check(set(indexed) == set(expected["counts"]), f"topics {sorted(indexed)}")

    encoders = {}
    for topic, want_list in expected["messages"].items():
        for i, (want, got) in enumerate(zip(want_list, indexed.get(topic, []))):
            schema, channel, message, decoded = got
            where = f"{topic}[{i}]"
            c.check(schema.encoding == "ros2msg" and channel.message_encoding == "cdr",
                    f"{where}: encodings {schema.encoding}/{channel.message_encoding}")
            c.check(schema.name == want["schema"], f"{where}: schema {schema.name}")
            c.check(message.log_time == want["log_time"], f"{where}: log_time {message.log_time}")
            c.check(message.publish_time == want["publish_time"],
                    f"{where}: publish_time {message.publish_time}")
            fields = plain(decoded)
            c.check(same(fields, want["fields"]), f"{where}: fields {fields} != {want['fields']}")
            if serialize_dynamic is not None:
                if schema.id not in encoders:
                    encoders[schema.id] = serialize_dynamic(schema.name, schema.data.decode())[schema.name]
                c.check(encoders[schema.id](decoded) == message.data,
                        f"{where}: mcap_ros2 re-encodes to different bytes")
    if serialize_dynamic is None:
        print("note: mcap_ros2._dynamic.serialize_dynamic not found; byte re-encoding not checked")

    print(f"read_recording: {c.passed} passed, {len(c.failures)} failed")
    return 1 if c.failures else 0


if __name__ == "__main__":
    sys.exit(main())
