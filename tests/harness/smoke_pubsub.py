#!/usr/bin/env python3
"""Smoke test of real rclpy + leg_msgs over DDS: two processes, one loopback namespace.

Run it inside a loopback-only namespace with the ROS environment (it refuses otherwise):

    launch_scripts/netns.sh -- bash -c '. launch_scripts/env.sh && exec python3 tests/harness/smoke_pubsub.py'

The orchestrator (no role argument) picks a ROS_DOMAIN_ID in 100..200 (unless one is set)
and a unique topic, starts a subscriber process and a publisher process of
leg_msgs/msg/LegJointAngles, and waits for both within a bounded time. The publisher waits
for discovery (get_subscription_count() > 0) before it sends COUNT messages; the subscriber
checks every field of every message and exits when it has them all; the publisher stays
until the subscriber has left, so reliable repairs can still be sent. Every child is
killed by pid in a finally block (and at exit) whatever happens. The last stdout line is a
JSON summary; the exit code is 0 only if all COUNT messages arrived, in order, intact.
"""

import argparse
import atexit
import json
import os
import random
import signal
import socket
import subprocess
import sys
import time

JOINTS = (
    "body_align", "hip_flexion", "hip_adduction", "hip_rotation", "knee_flexion",
    "knee_sliding", "knee_varus", "knee_medial", "knee_gap", "knee_rotation",
)


def expected(i):
    """Field values of message i: anatomical, within the default limits; body_align carries i."""
    return {
        "body_align": i * 1e-3,  # m; i < 50 keeps it within +-50 mm
        "hip_flexion": 0.5,
        "hip_adduction": -0.1,
        "hip_rotation": 0.2,
        "knee_flexion": 1.5,
        "knee_sliding": 0.0145,
        "knee_varus": 0.05,
        "knee_medial": -0.001,
        "knee_gap": 0.002,
        "knee_rotation": -0.3,
        "procedure": "knee_arthroscopy" if i % 2 else "",
        "frame_id": "W",
    }


def require_loopback_namespace():
    """Refuses to speak DDS unless lo is the only network interface (launch_scripts/netns.sh)."""
    names = sorted(name for _, name in socket.if_nameindex())
    if names != ["lo"]:
        sys.stderr.write(
            f"smoke_pubsub: interfaces {names}: not in a loopback-only namespace; "
            "run under launch_scripts/netns.sh\n"
        )
        sys.exit(3)


def qos(count):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=max(count, 10),
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


def run_pub(args):
    require_loopback_namespace()
    import rclpy
    from leg_msgs.msg import LegJointAngles

    out = {"role": "pub", "pid": os.getpid(), "sent": 0}
    rclpy.init()
    node = rclpy.create_node(f"legdh_smoke_pub_{os.getpid()}")
    try:
        pub = node.create_publisher(LegJointAngles, args.topic, qos(args.count))
        t0 = time.monotonic()
        deadline = t0 + args.timeout
        # Handshake: nothing is timed or sent before the subscriber is matched.
        while pub.get_subscription_count() == 0:
            if time.monotonic() > deadline:
                out["error"] = "no subscriber matched"
                return out
            rclpy.spin_once(node, timeout_sec=0.01)
        out["matched_after_s"] = round(time.monotonic() - t0, 3)
        for i in range(args.count):
            e = expected(i)
            msg = LegJointAngles()
            msg.header.stamp = node.get_clock().now().to_msg()
            msg.header.frame_id = e["frame_id"]
            for j in JOINTS:
                setattr(msg, j, e[j])
            msg.procedure = e["procedure"]
            pub.publish(msg)
            out["sent"] += 1
            time.sleep(args.period)
        # Stay (for reliable repairs) until the subscriber has what it wanted and left.
        while pub.get_subscription_count() > 0 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.02)
        out["subscriber_left"] = pub.get_subscription_count() == 0
        return out
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def run_sub(args):
    require_loopback_namespace()
    import rclpy
    from leg_msgs.msg import LegJointAngles

    out = {"role": "sub", "pid": os.getpid(), "received": 0, "order": [], "mismatches": []}
    latencies = []

    def on_msg(msg):
        now_ns = node.get_clock().now().nanoseconds
        i = round(msg.body_align * 1e3)
        e = expected(i)
        got = {j: getattr(msg, j) for j in JOINTS}
        got["procedure"] = msg.procedure
        got["frame_id"] = msg.header.frame_id
        if got != e:
            out["mismatches"].append({"index": i, "got": got, "want": e})
        out["order"].append(i)
        out["received"] += 1
        stamp_ns = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        latencies.append((now_ns - stamp_ns) / 1e9)

    rclpy.init()
    node = rclpy.create_node(f"legdh_smoke_sub_{os.getpid()}")
    try:
        node.create_subscription(LegJointAngles, args.topic, on_msg, qos(args.count))
        deadline = time.monotonic() + args.timeout
        while out["received"] < args.count and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        if latencies:
            out["first_latency_s"] = round(latencies[0], 4)
            out["max_latency_s"] = round(max(latencies), 4)
        return out
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


_children = []


def _kill_children():
    """Ends every child this process started, by pid: TERM, then KILL after 3 s."""
    for p in _children:
        if p.poll() is None:
            p.terminate()
    for p in _children:
        try:
            p.wait(timeout=3)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=3)


def _on_term(signum, _frame):
    raise SystemExit(128 + signum)


def run_orchestrator(args):
    require_loopback_namespace()
    atexit.register(_kill_children)
    signal.signal(signal.SIGTERM, _on_term)
    signal.signal(signal.SIGHUP, _on_term)

    env = dict(os.environ)
    if args.domain is not None:
        env["ROS_DOMAIN_ID"] = str(args.domain)
    elif "ROS_DOMAIN_ID" not in env:
        env["ROS_DOMAIN_ID"] = str(random.Random(os.getpid() ^ time.time_ns()).randint(100, 200))
    topic = f"/legdh_smoke_{os.getpid()}"
    common = ["--topic", topic, "--count", str(args.count), "--timeout", str(args.timeout),
              "--period", str(args.period)]
    summary = {"domain": int(env["ROS_DOMAIN_ID"]), "topic": topic, "count": args.count}
    t0 = time.monotonic()
    try:
        sub = subprocess.Popen([sys.executable, __file__, "sub", *common], env=env,
                               stdout=subprocess.PIPE, text=True)
        _children.append(sub)
        pub = subprocess.Popen([sys.executable, __file__, "pub", *common], env=env,
                               stdout=subprocess.PIPE, text=True)
        _children.append(pub)
        summary["pids"] = [sub.pid, pub.pid]
        limit = args.timeout + 15  # the roles stop themselves at --timeout; this is the backstop
        results = {}
        for name, p in (("sub", sub), ("pub", pub)):
            left = max(1.0, limit - (time.monotonic() - t0))
            try:
                stdout, _ = p.communicate(timeout=left)
            except subprocess.TimeoutExpired:
                summary.setdefault("errors", []).append(f"{name} did not finish in {limit} s")
                continue
            lines = [ln for ln in stdout.splitlines() if ln.startswith("{")]
            results[name] = json.loads(lines[-1]) if lines else {"error": f"no output, rc {p.returncode}"}
            results[name]["rc"] = p.returncode
    finally:
        _kill_children()
    summary.update(results)
    summary["elapsed_s"] = round(time.monotonic() - t0, 3)
    s = results.get("sub", {})
    ok = (
        s.get("received") == args.count
        and s.get("order") == list(range(args.count))
        and not s.get("mismatches")
        and results.get("pub", {}).get("sent") == args.count
        and s.get("rc") == 0
        and results.get("pub", {}).get("rc") == 0
        and not summary.get("errors")
    )
    summary["ok"] = ok
    return summary


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("role", nargs="?", choices=("pub", "sub"), help="(internal) run one side")
    ap.add_argument("--count", type=int, default=20, help="messages to send (< 50)")
    ap.add_argument("--timeout", type=float, default=30.0, help="seconds each side may take")
    ap.add_argument("--period", type=float, default=0.005, help="seconds between messages")
    ap.add_argument("--topic", default="/legdh_smoke")
    ap.add_argument("--domain", type=int, default=None, help="ROS_DOMAIN_ID (default: random 100..200)")
    args = ap.parse_args()
    if not 0 < args.count < 50:
        ap.error("--count must be 1..49")
    if args.role == "pub":
        out = run_pub(args)
        ok = out.get("sent") == args.count and "error" not in out
    elif args.role == "sub":
        out = run_sub(args)
        ok = out["received"] == args.count and not out["mismatches"]
    else:
        out = run_orchestrator(args)
        ok = out["ok"]
    print(json.dumps(out), flush=True)
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
