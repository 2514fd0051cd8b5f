"""A ROS 2 observer built from rmw_zenoh's conventions, on Eclipse's own Zenoh client
(`eclipse-zenoh`) and Foxglove's CDR decoder (`mcap-ros2-support`) — no teleop code: it
subscribes to the data keys given, reads every sample's attachment as rmw_zenoh's subscriber
does (int64 sequence number, int64 source time, a one-byte length 16 and the 16-byte GID),
decodes the payload from the .msg files of deploy/ros2/teleop_msgs, and lists the liveliness
tokens under @ros2_lv/<domain>/.

    ros2_listener.py --connect tcp/127.0.0.1:P [...] --domain 0 --seconds S \
        --msg-dir DIR --key KEY=TYPE [...]

Prints one JSON object: per key the sample count, whether every attachment parsed, whether
each publisher's sequence numbers rose by one, how many publishers, the first decoded message's fields; and the tokens seen.
"""

import argparse
import json
import struct
import threading
import time
from pathlib import Path

import zenoh
from mcap_ros2._dynamic import generate_dynamic


def schema_text(msg_dir: Path, full_type: str) -> str:
    """The ros2msg text of a type with its teleop_msgs dependencies appended, as rosbag2 writes."""
    name = full_type.split("/")[-1]
    text = (msg_dir / f"{name}.msg").read_text()
    deps = []
    for line in text.splitlines():
        token = line.split("#")[0].split()
        if token and token[0].startswith("teleop_msgs/"):
            deps.append(token[0].split("[")[0].split("/")[1])
    for dep in deps:
        text += "=" * 80 + f"\nMSG: teleop_msgs/{dep}\n" + (msg_dir / f"{dep}.msg").read_text()
    return text


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--connect", action="append", required=True)
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--seconds", type=float, required=True)
    ap.add_argument("--msg-dir", required=True)
    ap.add_argument("--key", action="append", required=True)
    a = ap.parse_args()

    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps(a.connect))
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)

    lock = threading.Lock()
    stats = {}
    subs = []
    for spec in a.key:
        key, full_type = spec.rsplit("=", 1)
        decode = generate_dynamic(full_type, schema_text(Path(a.msg_dir), full_type))[full_type]
        s = {"count": 0, "attachments_ok": True, "seq_backwards": 0, "seq_gaps": 0, "last_seq": {},
             "publishers": 0, "first": None, "decode_errors": 0}
        stats[key] = s

        def on_sample(sample, s=s, decode=decode):
            att = sample.attachment
            raw = bytes(att.to_bytes()) if att is not None else b""
            ok = len(raw) == 33 and raw[16] == 16
            seq = struct.unpack_from("<q", raw, 0)[0] if ok else None
            gid = raw[17:].hex() if ok else ""
            payload = bytes(sample.payload.to_bytes())
            try:
                msg = decode(payload)
            except Exception:  # noqa: BLE001 - counted, the test says what failed
                msg = None
            with lock:
                s["count"] += 1
                s["attachments_ok"] &= ok
                # Sequence numbers are per publisher (its GID): two sites publish events.
                # A gap is a sample lost under the mirror's `Drop` QoS; a step back a fault.
                last = s["last_seq"].get(gid)
                if seq is not None and last is not None and seq <= last:
                    s["seq_backwards"] += 1
                elif seq is not None and last is not None:
                    s["seq_gaps"] += seq - last - 1
                s["last_seq"][gid] = seq
                s["publishers"] = len(s["last_seq"])
                if msg is None:
                    s["decode_errors"] += 1
                elif s["first"] is None:
                    s["first"] = {f: repr(getattr(msg, f)) for f in msg.__slots__}

        subs.append(session.declare_subscriber(key, on_sample))

    tokens = set()
    token_sub = session.liveliness().declare_subscriber(
        f"@ros2_lv/{a.domain}/**", lambda s: tokens.add(str(s.key_expr)), history=True)
    time.sleep(a.seconds)
    for reply in session.liveliness().get(f"@ros2_lv/{a.domain}/**"):
        if reply.ok is not None:
            tokens.add(str(reply.ok.key_expr))
    token_sub.undeclare()
    for sub in subs:
        sub.undeclare()
    session.close()
    with lock:
        print(json.dumps({"keys": stats, "tokens": sorted(tokens)}))


if __name__ == "__main__":
    main()
