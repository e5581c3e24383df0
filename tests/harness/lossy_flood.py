#!/usr/bin/env python3
"""The harness side of tests/harness/test_node_flood_wedge.py, in its own process so that
it gets its own Fast DDS profile (FASTDDS_DEFAULT_PROFILES_FILE is read once per process):
floods the node with commands for FLOOD s, waits 2 s, then sends one command every 0.2 s
for up to WAIT s until one is answered. Prints one JSON line: the targets received during
the flood, the s after the flood until the first answer (null: none), and the number of
foot_target publishers this process sees at the end. ROS_DOMAIN_ID comes from the
environment."""

import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import legdh_harness as lh  # noqa: E402


def main(flood, wait):
    h = lh.Harness(int(os.environ["ROS_DOMAIN_ID"]), name="lossy_flood")
    try:
        h.handshake(timeout=15)
        targets = h.col["foot_target"]
        sent = 0
        t0 = time.monotonic()
        while time.monotonic() < t0 + flood:
            for _ in range(50):
                sent += 1
                h.pub["angles"].publish(h.angles_msg({"knee_flexion": 1e-5 * (sent % 1000)},
                                                     stamp=20_000_000_000 + sent))
        during = len(targets)
        time.sleep(2)
        t1 = time.monotonic()
        answered = None
        k = 0
        while answered is None and time.monotonic() < t1 + wait:
            k += 1
            if h.command({"knee_flexion": 0.0}, stamp=30_000_000_000 + k, timeout=0.2) is not None:
                answered = time.monotonic() - t1
        print(json.dumps({"sent": sent, "during": during, "answered_after": answered,
                          "publishers": h.sub["foot_target"].get_publisher_count()}), flush=True)
    finally:
        h.close()


if __name__ == "__main__":
    main(float(sys.argv[1]), float(sys.argv[2]))
