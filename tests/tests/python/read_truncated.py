#!/usr/bin/env python3
"""Reads a teleop MCAP recording that may end abruptly (its writer was killed) with the
third-party `mcap` streaming reader and `mcap-ros2-support`'s decoder, and prints, as one JSON
object, what it could read: messages per topic, the last log time per topic, every message
decoded (a failed decode is counted), and how reading ended.

A killed writer leaves no summary or footer, so only the streaming reader applies; it yields
every complete record and stops with an error at the incomplete tail, which is the expected
end and is reported, not raised.  Usage: read_truncated.py RECORDING
"""

import json
import sys
from collections import defaultdict

from mcap.reader import NonSeekingReader
from mcap_ros2.decoder import DecoderFactory


def main():
    path = sys.argv[1]
    counts = defaultdict(int)
    last_log_time = {}
    undecodable = 0
    ended = "end of file"
    with open(path, "rb") as f:
        reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
        it = reader.iter_decoded_messages(log_time_order=False)
        while True:
            try:
                schema, channel, message, decoded = next(it)
            except StopIteration:
                break
            except Exception as e:  # the incomplete tail of a killed writer's file
                ended = f"{type(e).__name__}: {e}"
                break
            counts[channel.topic] += 1
            last_log_time[channel.topic] = max(last_log_time.get(channel.topic, 0), message.log_time)
            if decoded is None or schema.encoding != "ros2msg" or channel.message_encoding != "cdr":
                undecodable += 1
    print(json.dumps({
        "counts": counts,
        "last_log_time": last_log_time,
        "undecodable": undecodable,
        "ended": ended,
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
