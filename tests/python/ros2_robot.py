"""A ROS 2 robot under ros2_control, emulated on Eclipse's Zenoh client (`eclipse-zenoh`) with
Foxglove's CDR codec (`mcap-ros2-support`) and rmw_zenoh's conventions as its source states
them — no teleop code. It stands in for a robot driver with an effort controller:

- publishes `sensor_msgs/msg/JointState` on JOINT_STATES at 1 kHz (joints in its own order,
  positions and velocities) and `geometry_msgs/msg/WrenchStamped` on WRENCH (a force sensor),
  each sample with rmw_zenoh's attachment (`attachment_helpers.cpp`: int64 sequence number,
  int64 source timestamp, then the GID as a length-16 sequence);
- subscribes `std_msgs/msg/Float64MultiArray` on EFFORT (forward_command_controller: one
  effort per joint of the controller, in `--command-joints` order) and applies it;
- declares its node, publisher and subscription liveliness tokens (`liveliness_utils.cpp`).

The data key expressions are `<domain>/<topic>/<dds type>/<RIHS01 hash>` (`rmw_publisher_data.cpp`,
`liveliness_utils.cpp`) with the hashes rosidl generated for Jazzy (HASHES below).

Physics: the `--joint` joint is the demo's slave device (mass-spring-damper of
deploy/devices/example_device.c, with its wall), seen through a lever: teleop position x =
SIGN * LEVER * q (m from rad), the effort tau the force SIGN * tau / LEVER at the tool, the
wall's force reported on the wrench's force z as SIGN * f * LEVER (so the site's map, with
position_scale = LEVER and force_scale = 1 / LEVER, undoes it). Semi-implicit Euler at the tick.

    ros2_robot.py --listen tcp/127.0.0.1:P --domain 0 --seconds S \
        --joint-states /arm/joint_states --effort /arm/effort_controller/commands \
        --wrench /arm/ft --joints wrist,elbow,shoulder --command-joints shoulder,elbow,wrist \
        --joint elbow --sign -1 --lever 0.5

Prints one JSON object on exit (SIGINT/SIGTERM, or after S seconds): the counts, what the
commands looked like, and the liveliness tokens seen with whether teleop's match rmw_zenoh's
format for the topics asked.
"""

import argparse
import json
import re
import signal
import struct
import threading
import time

import zenoh
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

# rosidl_generator_type_description's hashes (ROS 2 Jazzy's installed type descriptions).
HASHES = {
    "sensor_msgs/msg/JointState":
        "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
    "geometry_msgs/msg/WrenchStamped":
        "RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77",
    "std_msgs/msg/Float64MultiArray":
        "RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f",
}

TIME = "int32 sec\nuint32 nanosec\n"
HEADER = "builtin_interfaces/Time stamp\nstring frame_id\n"
DEFS = {
    "sensor_msgs/msg/JointState": "std_msgs/Header header\nstring[] name\nfloat64[] position\n"
        "float64[] velocity\nfloat64[] effort\n"
        + "=" * 80 + "\nMSG: std_msgs/Header\n" + HEADER
        + "=" * 80 + "\nMSG: builtin_interfaces/Time\n" + TIME,
    "geometry_msgs/msg/WrenchStamped": "std_msgs/Header header\ngeometry_msgs/Wrench wrench\n"
        + "=" * 80 + "\nMSG: std_msgs/Header\n" + HEADER
        + "=" * 80 + "\nMSG: builtin_interfaces/Time\n" + TIME
        + "=" * 80 + "\nMSG: geometry_msgs/Wrench\ngeometry_msgs/Vector3 force\n"
        "geometry_msgs/Vector3 torque\n"
        + "=" * 80 + "\nMSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n",
    "std_msgs/msg/Float64MultiArray": "std_msgs/MultiArrayLayout layout\nfloat64[] data\n"
        + "=" * 80 + "\nMSG: std_msgs/MultiArrayLayout\n"
        "std_msgs/MultiArrayDimension[] dim\nuint32 data_offset\n"
        + "=" * 80 + "\nMSG: std_msgs/MultiArrayDimension\nstring label\nuint32 size\n"
        "uint32 stride\n",
}

# The demo's slave device and wall (Scenario::free_then_wall; example_device.c's defaults).
MASS, DAMPING, STIFFNESS = 0.2, 8.4, 180.0
WALL_M, WALL_K, WALL_B = 0.0002, 3000.0, 2.0


def dds_type(full: str) -> str:
    pkg, kind, name = full.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def data_key(domain: int, topic: str, full: str) -> str:
    return f"{domain}/{topic.strip('/')}/{dds_type(full)}/{HASHES[full]}"


def attachment(seq: int, gid: bytes) -> bytes:
    return struct.pack("<qq", seq, time.time_ns()) + bytes([16]) + gid


def token_pattern(domain: int, kind: str, node: str, topic: str, full: str) -> re.Pattern:
    """rmw_zenoh's liveliness token of an entity (liveliness_utils.cpp, Entity::liveliness_keyexpr):
    @ros2_lv/<domain>/<zid>/<nid>/<eid>/<kind>/<enclave %>/<namespace %>/<node>/<topic with %>/
    <dds type>/<hash>/<qos>."""
    mangled = topic.replace("/", "%")
    return re.compile(
        rf"@ros2_lv/{domain}/[0-9a-f]+/\d+/\d+/{kind}/%/%/{re.escape(node)}/{re.escape(mangled)}/"
        rf"{re.escape(dds_type(full))}/{HASHES[full]}/[^/]+$")


class Robot:
    def __init__(self, a):
        self.a = a
        self.joints = a.joints.split(",")
        self.command_joints = a.command_joints.split(",")
        self.lock = threading.Lock()
        self.tau = 0.0
        self.q = self.qd = 0.0
        self.decode_effort = generate_dynamic(
            "std_msgs/msg/Float64MultiArray", DEFS["std_msgs/msg/Float64MultiArray"]
        )["std_msgs/msg/Float64MultiArray"]
        self.encode_js = serialize_dynamic(
            "sensor_msgs/msg/JointState", DEFS["sensor_msgs/msg/JointState"]
        )["sensor_msgs/msg/JointState"]
        self.encode_wrench = serialize_dynamic(
            "geometry_msgs/msg/WrenchStamped", DEFS["geometry_msgs/msg/WrenchStamped"]
        )["geometry_msgs/msg/WrenchStamped"]
        self.out = {"joint_states": 0, "wrenches": 0, "commands": 0, "attachments_ok": True,
                    "seq_backwards": 0, "seq_gaps": 0, "seq_first": None, "seq_last": None,
                    "publishers": 0, "data_lengths": [], "decode_errors": 0,
                    "other_joints_nonzero": 0, "max_abs_effort": 0.0, "max_abs_x_m": 0.0,
                    "first_command_after_s": None, "tokens": [], "teleop_tokens": {}}
        self.last_seq = {}
        self.start = time.monotonic()

    def on_effort(self, sample):
        raw = bytes(sample.attachment.to_bytes()) if sample.attachment is not None else b""
        ok = len(raw) == 33 and raw[16] == 16
        try:
            msg = self.decode_effort(bytes(sample.payload.to_bytes()))
            data = list(msg.data)
        except Exception:  # noqa: BLE001 - counted; the test says what failed
            data = None
        with self.lock:
            o = self.out
            o["attachments_ok"] &= ok
            if ok:
                seq, gid = struct.unpack_from("<q", raw, 0)[0], raw[17:]
                # rmw_zenoh numbers each publish; the effort publisher's QoS drops samples
                # when a reader stalls, so a gap is a loss, a step back a fault.
                last = self.last_seq.get(gid)
                if last is not None and seq <= last:
                    o["seq_backwards"] += 1
                elif last is not None:
                    o["seq_gaps"] += seq - last - 1
                if o["seq_first"] is None:
                    o["seq_first"] = seq
                o["seq_last"] = seq
                self.last_seq[gid] = seq
                o["publishers"] = len(self.last_seq)
            if data is None:
                o["decode_errors"] += 1
                return
            o["commands"] += 1
            if o["first_command_after_s"] is None:
                o["first_command_after_s"] = time.monotonic() - self.start
            if len(data) not in o["data_lengths"]:
                o["data_lengths"].append(len(data))
            if len(data) != len(self.command_joints):
                return
            mine = self.command_joints.index(self.a.joint)
            o["other_joints_nonzero"] += sum(1 for i, v in enumerate(data) if i != mine and v)
            o["max_abs_effort"] = max(o["max_abs_effort"], abs(data[mine]))
            self.tau = data[mine]

    def step(self, dt):
        """One tick of the device in teleop units, returning the wall's force on it."""
        s, lever = self.a.sign, self.a.lever
        x, v = s * lever * self.q, s * lever * self.qd
        with self.lock:
            f_cmd = s * self.tau / lever
        env = min(0.0, -(WALL_K * (x - WALL_M) + WALL_B * v)) if x > WALL_M else 0.0
        acc = (f_cmd + env - DAMPING * v - STIFFNESS * x) / MASS
        v += acc * dt
        x += v * dt
        self.q, self.qd = x / (s * lever), v / (s * lever)
        self.out["max_abs_x_m"] = max(self.out["max_abs_x_m"], abs(x))
        return env

    def joint_state(self, now_ns):
        names, pos, vel = [], [], []
        for j in self.joints:
            names.append(j)
            pos.append(self.q if j == self.a.joint else 0.25)
            vel.append(self.qd if j == self.a.joint else 0.0)
        return self.encode_js({
            "header": {"stamp": {"sec": now_ns // 10**9, "nanosec": now_ns % 10**9},
                       "frame_id": ""},
            "name": names, "position": pos, "velocity": vel, "effort": [],
        })

    def wrench(self, now_ns, env):
        fz = self.a.sign * env * self.a.lever
        return self.encode_wrench({
            "header": {"stamp": {"sec": now_ns // 10**9, "nanosec": now_ns % 10**9},
                       "frame_id": "tool"},
            "wrench": {"force": {"x": 0.0, "y": 0.0, "z": fz},
                       "torque": {"x": 0.0, "y": 0.0, "z": 0.0}},
        })


def declare_tokens(session, a, zid):
    node = "robot_driver"
    base = f"@ros2_lv/{a.domain}/{zid}/0"
    qos = "::,1:,:,:,,"
    keep = [session.liveliness().declare_token(f"{base}/0/NN/%/%/{node}")]
    for eid, (kind, topic, full) in enumerate([
        ("MP", a.joint_states, "sensor_msgs/msg/JointState"),
        ("MP", a.wrench, "geometry_msgs/msg/WrenchStamped"),
        ("MS", a.effort, "std_msgs/msg/Float64MultiArray"),
    ], start=1):
        keep.append(session.liveliness().declare_token(
            f"{base}/{eid}/{kind}/%/%/{node}/{topic.replace('/', '%')}/{dds_type(full)}/"
            f"{HASHES[full]}/{qos}"))
    return keep


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--listen", required=True)
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--seconds", type=float, required=True)
    ap.add_argument("--joint-states", required=True)
    ap.add_argument("--effort", required=True)
    ap.add_argument("--wrench", required=True)
    ap.add_argument("--joints", required=True)
    ap.add_argument("--command-joints", required=True)
    ap.add_argument("--joint", required=True)
    ap.add_argument("--sign", type=float, default=1.0)
    ap.add_argument("--lever", type=float, default=1.0)
    ap.add_argument("--teleop-node", default="teleop_slave_robot")
    a = ap.parse_args()

    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("listen/endpoints", json.dumps([a.listen]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)
    zid = str(session.info.zid())
    robot = Robot(a)
    tokens = declare_tokens(session, a, zid)
    js_pub = session.declare_publisher(data_key(a.domain, a.joint_states, "sensor_msgs/msg/JointState"))
    w_pub = session.declare_publisher(data_key(a.domain, a.wrench, "geometry_msgs/msg/WrenchStamped"))
    sub = session.declare_subscriber(
        data_key(a.domain, a.effort, "std_msgs/msg/Float64MultiArray"), robot.on_effort)
    seen = set()
    token_sub = session.liveliness().declare_subscriber(
        f"@ros2_lv/{a.domain}/**", lambda s: seen.add(str(s.key_expr)), history=True)

    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    gid_js, gid_w = bytes(range(16)), bytes(range(16, 32))
    period, seq = 1e-3, 0
    nxt = time.monotonic()
    end = nxt + a.seconds
    while not stop.is_set() and time.monotonic() < end:
        env = robot.step(period)
        now_ns = time.time_ns()
        seq += 1
        js_pub.put(robot.joint_state(now_ns), attachment=attachment(seq, gid_js))
        w_pub.put(robot.wrench(now_ns, env), attachment=attachment(seq, gid_w))
        robot.out["joint_states"] += 1
        robot.out["wrenches"] += 1
        nxt += period
        delay = nxt - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        elif delay < -0.05:
            nxt = time.monotonic()  # far behind (the host held us): do not burst to catch up
    token_sub.undeclare()
    sub.undeclare()
    patterns = {
        "node": re.compile(rf"@ros2_lv/{a.domain}/[0-9a-f]+/\d+/\d+/NN/%/%/{a.teleop_node}$"),
        "joint_states_subscription": token_pattern(
            a.domain, "MS", a.teleop_node, a.joint_states, "sensor_msgs/msg/JointState"),
        "wrench_subscription": token_pattern(
            a.domain, "MS", a.teleop_node, a.wrench, "geometry_msgs/msg/WrenchStamped"),
        "effort_publisher": token_pattern(
            a.domain, "MP", a.teleop_node, a.effort, "std_msgs/msg/Float64MultiArray"),
    }
    with robot.lock:
        robot.out["tokens"] = sorted(seen)
        robot.out["teleop_tokens"] = {
            name: any(p.match(t) for t in seen) for name, p in patterns.items()}
        print(json.dumps(robot.out), flush=True)
    del tokens
    session.close()


if __name__ == "__main__":
    main()
