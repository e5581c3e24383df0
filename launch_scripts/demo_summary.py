#!/usr/bin/env python3
"""Prints one summary line per second of the node's /leg/model_error stream (for demo.sh).

Runs until the process given by --until-pid exits (the bag player), then prints the
totals. Needs the ROS venv (`. launch_scripts/env.sh`) and must run inside the same
loopback-only namespace as the node.
"""

import argparse
import math
import os
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from leg_msgs.msg import ModelError


def alive(pid):
    try:
        os.kill(pid, 0)
    except OSError:
        return False
    return True


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--until-pid", type=int, required=True)
    args = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node("leg_dh_demo_summary")
    window, total = [], {"n": 0, "within": 0, "coupled_max": 0.0}

    def on_error(m):
        window.append(m)
        total["n"] += 1
        total["within"] += int(m.within_bound)
        total["coupled_max"] = max(total["coupled_max"], m.foot_error_coupled_norm)

    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(ModelError, "/leg/model_error", on_error, qos)
    last = time.monotonic()
    print("t(s)  samples/s  knee err (mm)  foot err paper (mm)  foot err coupled (mm)  e_max (mm)  within", flush=True)
    start = last
    while alive(args.until_pid):
        rclpy.spin_once(node, timeout_sec=0.05)
        now = time.monotonic()
        if now - last >= 1.0:
            if window:
                med = lambda xs: sorted(xs)[len(xs) // 2]
                print(f"{now - start:4.0f}  {len(window):9d}  "
                      f"{1e3 * med([m.knee_error_norm for m in window]):13.3f}  "
                      f"{1e3 * max(m.foot_error_norm for m in window):19.2f}  "
                      f"{1e3 * max(m.foot_error_coupled_norm for m in window):21.3f}  "
                      f"{1e3 * window[-1].uncertainty_bound:10.2f}  "
                      f"{sum(m.within_bound for m in window)}/{len(window)}", flush=True)
            else:
                print(f"{now - start:4.0f}  no model_error yet", flush=True)
            window.clear()
            last = now
    end = time.monotonic() + 0.5
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    print(f"total: {total['n']} model_error samples, {total['within']} within e_max, "
          f"coupled foot error max {1e3 * total['coupled_max']:.3f} mm", flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0 if total["n"] > 0 and math.isfinite(total["coupled_max"]) else 1


if __name__ == "__main__":
    raise SystemExit(main())
