#!/usr/bin/env python3
"""The node's resident memory and CPU at 120 Hz: commands and tracking at 120 Hz for D seconds.

CPU% = (utime + stime) growth over the wall time (/proc/PID/stat), RSS = VmRSS at the end
and VmHWM (peak) from /proc/PID/status; idle figures over the same time before the load.
The rclpy echo under the same command load is measured beside it for scale.

    launch_scripts/netns.sh -- bash -c '. launch_scripts/env.sh && python3 tests/bench/bench_resources.py --seconds 30'
"""

import argparse
import os
import subprocess
import sys
import time

import benchlib as bl

lh = bl.lh


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--load", choices=("both", "commands", "tracking"), default="both",
                    help="what runs at 120 Hz during the measurement")
    ap.add_argument("--joint-states", action="store_true",
                    help="also subscribe /leg/joint_states (as robot_state_publisher would)")
    ap.add_argument("--json", default=None)
    bl.add_cpus_argument(ap)
    args = ap.parse_args()
    domain, workdir = bl.setup("bench_resources")
    from leg_msgs.msg import LegJointAngles

    bag = workdir / "res_120hz.mcap"
    subprocess.run([lh.leg_dh_bin(), "simulate", "--out", str(bag), "--duration", str(args.seconds + 2),
                    "--seed", "9"], check=True, capture_output=True, timeout=600)
    # With tracking, commands follow the tracked leg: the latest measured angles, clamped
    # into the limits, sent in step with the bag. The first is judged against the measured
    # foot (no target published yet), the rest against the last published target; the
    # simulated session moves the foot at most ~0.25 m/s and 0.7 rad/s (over 25 ms), inside
    # max_foot_speed and max_foot_angular_speed.
    import yaml

    limits = yaml.safe_load(open(lh.ROOT / "config" / "default.yaml"))["leg_dh"]["ros__parameters"]["joint_limits"]
    node = bl.start_node(domain, workdir, params=bag.with_suffix(".yaml"), name="res", cpus=args.node_cpus)
    echo = bl.start_echo(domain)
    h = lh.Harness(domain, collect=("foot_target", "model_error") + (("joint_states",) if args.joint_states else ()))
    try:
        echo_pub = h.node.create_publisher(LegJointAngles, "/echo/desired_joint_angles", lh.qos(100))
        h.handshake(inputs=("angles", "pelvis", "femur", "tibia"), outputs=("foot_target", "model_error"))
        assert lh.wait_until(lambda: echo_pub.get_subscription_count() > 0, 20)
        time.sleep(1.0)
        idle_t0 = bl.thread_times(node.pid)
        idle0 = (bl.proc_stat(node.pid), bl.proc_stat(echo.pid), time.monotonic())
        time.sleep(args.seconds / 2)
        idle1 = (bl.proc_stat(node.pid), bl.proc_stat(echo.pid), time.monotonic())
        idle_threads = bl.thread_delta(idle_t0, bl.thread_times(node.pid), idle1[2] - idle0[2])
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        player = subprocess.Popen(["sleep", "1000"]) if args.load == "commands" else subprocess.Popen([sys.executable, str(lh.ROOT / "tests" / "harness" / "bag_player.py"), str(bag)],
                                  stdout=subprocess.DEVNULL, env=env)
        bl._children.append(player)
        if args.load != "commands":
            assert h.col["model_error"].wait_count(1, 10.0) >= 1, "no model_error from the player"
        n = int(args.seconds * 120)
        t0 = bl.thread_times(node.pid)
        l0 = (bl.proc_stat(node.pid), bl.proc_stat(echo.pid), time.monotonic())
        for i in bl.paced(n, 120.0):
            if args.load == "tracking":
                continue
            if args.load == "commands":
                # No tracking: the limits start from the straight leg; a smooth path.
                m = h.angles_msg(bl.trajectory(i), stamp=(1000 + i) * 1_000_000_000)
                h.pub["angles"].publish(m)
                echo_pub.publish(m)
                continue
            a = h.col["model_error"].msgs(len(h.col["model_error"]) - 1)[0].measured_angles
            c = {j: min(max(getattr(a, j), limits[j]["lower"] + 1e-6), limits[j]["upper"] - 1e-6) for j in lh.JOINTS}
            m = h.angles_msg(c, stamp=(1000 + i) * 1_000_000_000)
            h.pub["angles"].publish(m)
            echo_pub.publish(m)
        l1 = (bl.proc_stat(node.pid), bl.proc_stat(echo.pid), time.monotonic())
        threads = bl.thread_delta(t0, bl.thread_times(node.pid), l1[2] - l0[2])
        bl.stop_child(player)

        def cpu(a, b, k):
            return 100 * (b[k][0] - a[k][0]) / (b[2] - a[2])

        out = {"seconds": args.seconds, "commands": n, "model_errors": len(h.col["model_error"]),
               "foot_targets": len(h.col["foot_target"]),
               "leg_dh": {"idle_cpu_percent": cpu(idle0, idle1, 0), "load_cpu_percent": cpu(l0, l1, 0),
                          "rss_mib": l1[0][1] / 1024, "hwm_mib": l1[0][2] / 1024},
               "rclpy_echo": {"idle_cpu_percent": cpu(idle0, idle1, 1), "load_cpu_percent": cpu(l0, l1, 1),
                              "rss_mib": l1[1][1] / 1024, "hwm_mib": l1[1][2] / 1024,
                              "note": "commands only, no tracking"},
               "leg_dh_threads": threads, "leg_dh_idle_threads": idle_threads}
        rows = [[k, f"{v['idle_cpu_percent']:.2f}", f"{v['load_cpu_percent']:.2f}", f"{v['rss_mib']:.1f}",
                 f"{v['hwm_mib']:.1f}"] for k, v in out.items() if isinstance(v, dict)]
        bl.table(rows, ["impl", "idle CPU %", "120 Hz CPU %", "RSS MiB", "peak RSS MiB"])
        bl.table([[t["tid"], t["thread"], f"{t['cpu_percent']:.2f}", f"{t['switches_per_s']:.0f}"] for t in threads
                  if t["cpu_percent"] >= 0.005 or t["switches_per_s"] >= 0.5],
                 ["tid", "leg_dh thread", "CPU %", "switches/s"])
        print(f"{out['foot_targets']} foot targets, {out['model_errors']} model errors during the load "
              f"(target: RSS < 20 MiB, CPU < 3 % of a core)")
        bl.write_json(args.json or workdir / "resources.json", out)
        return 0
    finally:
        h.close()
        bl.stop_child(echo)
        node.stop()


if __name__ == "__main__":
    raise SystemExit(main())
