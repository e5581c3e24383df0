#!/usr/bin/env python3
"""A burst of 1,000 desired-angle messages, published back to back (writer depth 1,000).

Counts the foot targets that come back (all must), and messages per second from the first
publish to the last answer, for leg_dh node and for the rclpy echo (its reader depth 1,000;
the node's command reader is whatever the node declares). Every command of a burst is the
same pose (distinct stamps): the node judges speed over arrival time, and a burst arrives
at ~30,000 msg/s, so any motion along it would read as fast (with the node keeping its
last 64 targets, the speed reference of a burst is < 1 ms old). The node's work per
command (checks, FK, publish) does not depend on the values. The leg is brought to that
pose 0.5 s before the first burst.

    launch_scripts/netns.sh -- bash -c '. launch_scripts/env.sh && python3 tests/bench/bench_burst.py'
"""

import argparse
import time

import benchlib as bl

lh = bl.lh


POSE = {"knee_flexion": 0.012, "hip_flexion": 0.003}  # 5 mm from the straight leg


def burst_values(k, n):
    """Command k of n: the one pose (no motion at any arrival rate)."""
    return dict(POSE)


def burst(h, pub, col, n, stamp_base, settle):
    start = len(col)
    msgs = [h.angles_msg(burst_values(k, n), stamp=(stamp_base + k) * 1_000_000_000) for k in range(n)]
    t0 = time.perf_counter_ns()
    w0 = time.time_ns()
    for m in msgs:
        pub.publish(m)
    t_pub = time.perf_counter_ns()
    col.wait_count(start + n, settle)
    items = col.snapshot_arrivals(start)
    # Targets come back with their commands' tags (legdh_harness stamps on its own clock).
    want = {(stamp_base + k) * 1_000_000_000 for k in range(n)}
    got = [(t, a[0], lh.stamp_ns(m.header.stamp)) for t, a, m in items if lh.stamp_ns(m.header.stamp) in want]
    answered = len({s for _, _, s in got})
    t_last = max((t for t, _, _ in got), default=t0)
    # The harness's Python executor takes ~0.5 ms a message, so the callback times are
    # its pace; the DDS arrival of the last answer is the implementation's.
    a_last = max((a for _, a, _ in got), default=w0)
    return {"sent": n, "answered": answered, "publish_s": (t_pub - t0) / 1e9,
            "last_answer_s": (t_last - t0) / 1e9, "last_arrival_s": (a_last - w0) / 1e9,
            "msgs_per_s": answered / ((t_last - t0) / 1e9) if answered else 0.0,
            "msgs_per_s_at_arrival": answered / ((a_last - w0) / 1e9) if answered else 0.0}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", default=None)
    bl.add_cpus_argument(ap)
    args = ap.parse_args()
    domain, workdir = bl.setup("bench_burst")
    from geometry_msgs.msg import PoseStamped
    from leg_msgs.msg import LegJointAngles

    node = bl.start_node(domain, workdir, cpus=args.node_cpus)
    echo = bl.start_echo(domain, depth=args.count)
    h = lh.Harness(domain, collect=("foot_target",))
    try:
        deep = lh.qos(args.count)
        pub = h.node.create_publisher(LegJointAngles, lh.TOPICS["angles"], deep)
        col = lh.Collector(h.tag_target)
        h.node.create_subscription(PoseStamped, lh.TOPICS["foot_target"], col, deep)
        echo_pub = h.node.create_publisher(LegJointAngles, "/echo/desired_joint_angles", deep)
        echo_col = lh.Collector(h.tag_target)
        echo_sub = h.node.create_subscription(PoseStamped, "/echo/foot_target", echo_col, deep)
        ok = lambda: (pub.get_subscription_count() > 0 and echo_pub.get_subscription_count() > 0  # noqa: E731
                      and h.sub["foot_target"].get_publisher_count() > 0 and echo_sub.get_publisher_count() > 0)
        if not lh.wait_until(ok, 20):
            raise TimeoutError("not matched")
        time.sleep(0.3)
        out = {"count": args.count, "impl": {"leg_dh": [], "rclpy_echo": []}}
        # To the bursts' pose in one step (5 mm, under max_foot_step), 0.5 s before the first.
        first = h.angles_msg(POSE, stamp=900_000 * 1_000_000_000)
        pub.publish(first)
        if not col.wait_for(lambda m: lh.stamp_ns(m.header.stamp) == 900_000 * 1_000_000_000, 3.0):
            raise RuntimeError("the node refused the bursts' pose")
        time.sleep(0.5)
        for r in range(args.repeat):
            for name, p, c, base in (("leg_dh", pub, col, 1000), ("rclpy_echo", echo_pub, echo_col, 500_000)):
                res = burst(h, p, c, args.count, base + r * 10_000, settle=10.0)
                out["impl"][name].append(res)
                print(f"burst {r + 1} {name:>10}: {res['answered']}/{res['sent']} answered,"
                      f" {res['msgs_per_s']:.0f} msg/s at the callback,"
                      f" {res['msgs_per_s_at_arrival']:.0f} msg/s at DDS arrival", flush=True)
        rows = []
        for name, runs in out["impl"].items():
            rows.append([name, args.count, min(x["answered"] for x in runs),
                         f"{bl.median([x['msgs_per_s'] for x in runs]):.0f}",
                         f"{bl.median([x['msgs_per_s_at_arrival'] for x in runs]):.0f}",
                         f"{bl.median([x['publish_s'] for x in runs]) * 1e3:.1f}",
                         f"{bl.median([x['last_answer_s'] for x in runs]) * 1e3:.1f}",
                         f"{bl.median([x['last_arrival_s'] for x in runs]) * 1e3:.1f}"])
        print()
        bl.table(rows, ["impl", "burst", "min answered", "msg/s (callback)", "msg/s (arrival)", "publish ms",
                        "last callback ms", "last arrival ms"])
        bl.write_json(args.json or workdir / "burst.json", out)
        return 0 if all(x["answered"] == args.count for x in out["impl"]["leg_dh"]) else 1
    finally:
        h.close()
        bl.stop_child(echo)
        node.stop()


if __name__ == "__main__":
    raise SystemExit(main())
