#!/usr/bin/env python3
"""The energy of the network between the two devices of one teleop run, computed from the
run's two MCAP recordings with readers nobody on the project wrote (`mcap`,
`mcap-ros2-support`), as an independent check of time-domain passivity.

At each recorded tick of a site, the work of its recorded actuator force over the
displacement since its previous tick, w = scale * sum_i f_i * (x_i - x_i_before), is energy
out of the network into the device (w > 0) or into the network (w < 0); scale is 1/(n_f*n_p)
at the master (slave-equivalent units) and 1 at the slave. The network's stored energy at
time t is E_net(t) = sum over both sites, up to t, of -w. Passive means E_net(t) >= 0 for all t.

The master numbers its ticks by deadline (a tick after k skipped deadlines is k+1 on), the
slave one by one; a gap beyond that means a tick is missing and the script fails.

Prints one JSON object: min_net_j, final_net_j, ticks per site. Usage:
net_energy.py MASTER_MCAP SLAVE_MCAP --n-p N_P --n-f N_F
"""

import argparse
import json
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def ticks(path, schema_name):
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, _channel, _message, msg in reader.iter_decoded_messages(log_time_order=True):
            if schema.name == schema_name:
                yield msg


def port(msgs, x_of, f_of, stamp_of, skipped_of, scale, site):
    """(stamp, running sum of -w) after each tick."""
    out, total, before = [], 0.0, None
    for m in msgs:
        if before is not None:
            if m.seq != before.seq + 1 + skipped_of(m):
                raise SystemExit(f"{site}: tick {before.seq} is followed by {m.seq}: a tick is missing")
            w = scale * sum(f * (x - x0) for f, x, x0 in zip(f_of(m), x_of(m), x_of(before)))
            total -= w
        out.append((stamp_of(m), total))
        before = m
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("master")
    ap.add_argument("slave")
    ap.add_argument("--n-p", type=float, required=True)
    ap.add_argument("--n-f", type=float, required=True)
    a = ap.parse_args()
    master = port(ticks(a.master, "teleop_msgs/msg/MasterState"),
                  lambda m: m.x_m, lambda m: m.f_ma, lambda m: m.master_time_ns,
                  lambda m: m.deadlines_skipped, 1.0 / (a.n_f * a.n_p), "master")
    slave = port(ticks(a.slave, "teleop_msgs/msg/SlaveState"),
                 lambda m: m.x_s, lambda m: m.f_sa_applied, lambda m: m.slave_time_ns,
                 lambda m: 0, 1.0, "slave")
    if not master or not slave:
        raise SystemExit("a recording holds no ticks")
    events = sorted([(t, 0, v) for t, v in master] + [(t, 1, v) for t, v in slave])
    last = [0.0, 0.0]
    lowest = float("inf")
    for _t, site, v in events:
        last[site] = v
        lowest = min(lowest, last[0] + last[1])
    print(json.dumps({"min_net_j": lowest, "final_net_j": last[0] + last[1],
                      "master_ticks": len(master), "slave_ticks": len(slave)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
