#!/usr/bin/env python3
"""A device process on the teleop device link, version 1, in Python (standard library only).

The same device as example_device.c: per axis a mass-spring-damper (the device with its
local loop), an optional wall and a constant push (a scripted hand); it streams readings to
a site at a fixed rate, applies the site's actuator forces, and holds zero force after 20 ms
without a valid command. The layout is docs/device-link.md; `struct` is the whole codec.

    python3 deploy/devices/emulated_device.py --site 127.0.0.1:9100 --axes 1 --rate-hz 1000

As a master with a scripted hand: `--report hand --hand-force 0:0,0.5:2,1.5:-2,2:0` (the hand's
force, piecewise linear in seconds, held after the last point; `--push-n F` adds a constant
push). The script starts when the site starts applying force with the enable pressed — the
operator begins once the site engages, as teleop's simulated operator starts at the first
engage. `--enable-after-ms T --release-at-ms A --release-for-ms R` script the operator's
deadman: pressed T ms after start, released for R ms from A ms after the site first applied
force (the hand lets go while released; pressed again, its script restarts at the next
engage). As a slave against a wall: `--wall-m 0.005
--wall-stiffness 2000` (the reading then carries the environment's force on the device,
negative in the wall, as the sites' f_e is). At exit (after --duration-s, or SIGINT/SIGTERM)
it prints one line of counts.
"""

import argparse
import math
import signal
import socket
import struct
import sys
import time

AXES = 6
READING = struct.Struct("<4sIQBBHI6d6d6dQ")  # 176 bytes
COMMAND = struct.Struct("<4sIQBBHI6dQ")  # 80 bytes
FLAG_ENABLE, FLAG_FAULT = 0x01, 0x02
COMMAND_TIMEOUT_S = 0.020
assert READING.size == 176 and COMMAND.size == 80


def unpack_command(data):
    """The command in `data`, or None when it is not a valid v1 command."""
    if len(data) != COMMAND.size:
        return None
    magic, seq, site_ns, axes, mode, r16, r32, *rest = COMMAND.unpack(data)
    forces, reading_seq = rest[:AXES], rest[AXES]
    if magic != b"TDC1" or r16 or r32 or seq == 0 or not 1 <= axes <= AXES or mode > 1:
        return None
    if any(not math.isfinite(f) for f in forces) or any(f != 0.0 for f in forces[axes:]):
        return None
    return {"seq": seq, "axes": axes, "mode": mode, "force_n": forces, "reading_seq": reading_seq}


def pack_reading(seq, t_ns, axes, enable, x, v, f, applied):
    pad = [0.0] * (AXES - axes)
    flags = FLAG_ENABLE if enable else 0
    return READING.pack(b"TDR1", seq, t_ns, axes, flags, 0, 0,
                        *(x[:axes] + pad), *(v[:axes] + pad), *(f[:axes] + pad), applied)


def waypoints(text):
    """`T:F,T:F,...` (s, N), times increasing, as [(t, f)]."""
    try:
        pts = [tuple(float(v) for v in p.split(":")) for p in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--hand-force is T:F,T:F,... in s and N, got {text!r}")
    if any(len(p) != 2 or not all(map(math.isfinite, p)) for p in pts):
        raise argparse.ArgumentTypeError(f"--hand-force is T:F,T:F,... (finite), got {text!r}")
    if any(b[0] <= a[0] for a, b in zip(pts, pts[1:])):
        raise argparse.ArgumentTypeError(f"--hand-force times must increase, got {text!r}")
    return pts


def interpolate(pts, t):
    """Piecewise-linear through `pts`, held beyond the ends (as teleop's scenarios are)."""
    if t <= pts[0][0]:
        return pts[0][1]
    for (t0, f0), (t1, f1) in zip(pts, pts[1:]):
        if t < t1:
            return f0 + (f1 - f0) * (t - t0) / (t1 - t0)
    return pts[-1][1]


def site_address(text):
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise argparse.ArgumentTypeError(f"--site is IP:PORT, got {text!r}")
    return host, int(port)


def finite(text):
    v = float(text)
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"needs a finite number, got {text!r}")
    return v


def parse():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--site", type=site_address, required=True, help="the site's --device udp:ADDR")
    p.add_argument("--axes", type=int, default=1, choices=range(1, AXES + 1))
    p.add_argument("--rate-hz", type=finite, default=1000.0)
    p.add_argument("--duration-s", type=finite, default=None, help="default: until SIGINT/SIGTERM")
    p.add_argument("--mass-kg", type=finite, default=0.2)
    p.add_argument("--damping", type=finite, default=8.4, help="N·s/m")
    p.add_argument("--stiffness", type=finite, default=180.0, help="N/m")
    p.add_argument("--push-n", type=finite, default=0.0, help="constant external force, N")
    p.add_argument("--wall-m", type=finite, default=math.inf)
    p.add_argument("--wall-stiffness", type=finite, default=0.0, help="N/m")
    p.add_argument("--wall-damping", type=finite, default=0.0, help="N·s/m")
    p.add_argument("--report", choices=["hand", "wall"], default="wall")
    p.add_argument("--hand-force", type=waypoints, default=[(0.0, 0.0)],
                   help="T:F,... the hand's force, s since the site engaged, N")
    p.add_argument("--enable-after-ms", type=finite, default=0.0)
    p.add_argument("--release-at-ms", type=finite, default=math.inf,
                   help="release the enable this long after the site first applied force, ms")
    p.add_argument("--release-for-ms", type=finite, default=0.0)
    a = p.parse_args()
    if a.mass_kg <= 0 or not 1 <= a.rate_hz <= 20000:
        p.error("--mass-kg must be > 0 and --rate-hz in 1..20000")
    return a


def main():
    a = parse()
    stop = []
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.append(1))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setblocking(False)
    site = (socket.gethostbyname(a.site[0]), a.site[1])
    n = a.axes
    x, v, f_cmd = [0.0] * n, [0.0] * n, [0.0] * n
    dt, start = 1.0 / a.rate_hz, time.monotonic()
    seq, last_cmd, last_cmd_t, command = 1, 0, None, None
    first_apply = None  # when the site first applied force
    hand_t0 = None  # when the hand's script started (the site applying, the enable pressed)
    readings = rejected = applied_ticks = 0
    max_abs_x = 0.0
    next_t = start
    while not stop:
        now = time.monotonic()
        if a.duration_s is not None and now - start >= a.duration_s:
            break
        while True:  # every pending datagram; keep the newest valid command from the site
            try:
                data, sender = sock.recvfrom(COMMAND.size + 1)
            except BlockingIOError:
                break
            c = unpack_command(data) if sender == site else None
            if c is None or c["seq"] <= last_cmd:
                rejected += 1
                continue
            command, last_cmd, last_cmd_t = c, c["seq"], now
        fresh = command is not None and now - last_cmd_t <= COMMAND_TIMEOUT_S
        apply = fresh and command["mode"] == 1
        f_cmd = [command["force_n"][i] if apply else 0.0 for i in range(n)]
        applied_ticks += apply
        if apply and first_apply is None:
            first_apply = now
        since_ms = (now - first_apply) * 1e3 if first_apply is not None else -math.inf
        enable = (now - start) * 1e3 >= a.enable_after_ms and not (
            a.release_at_ms <= since_ms < a.release_at_ms + a.release_for_ms)
        if not enable:
            hand_t0 = None
        elif apply and hand_t0 is None:
            hand_t0 = now
        # The operator's hand pushes while the enable is pressed, and lets go when it is not.
        hand = a.push_n + interpolate(a.hand_force, now - hand_t0) if hand_t0 is not None else 0.0
        walls = []
        for i in range(n):
            # The environment's force on the device: pushes back in the wall, never pulls.
            depth = x[i] - a.wall_m
            wall = min(0.0, -(a.wall_stiffness * depth + a.wall_damping * v[i])) if depth > 0 else 0.0
            acc = (f_cmd[i] + hand + wall - a.damping * v[i] - a.stiffness * x[i]) / a.mass_kg
            v[i] += acc * dt
            x[i] += v[i] * dt
            max_abs_x = max(max_abs_x, abs(x[i]))
            walls.append(wall)
        forces = [hand] * n if a.report == "hand" else walls
        t_ns = time.monotonic_ns()
        try:
            sock.sendto(pack_reading(seq, t_ns, n, enable, x, v, forces, last_cmd), site)
        except BlockingIOError:
            pass  # the next reading supersedes it
        seq += 1
        readings += 1
        next_t += dt
        time.sleep(max(0.0, next_t - time.monotonic()))
    print(f"emulated_device: readings={readings} commands={last_cmd} applied_ticks={applied_ticks} "
          f"rejected={rejected} max_abs_x_m={max_abs_x:.6g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
