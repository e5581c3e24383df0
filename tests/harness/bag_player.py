#!/usr/bin/env python3
"""Plays the tracking topics of a bag into the live node, keeping the recorded timing.

The bag is read with independent readers, not leg_dh's: a `.mcap` file with `mcap` +
`mcap-ros2-support`'s decoder, a rosbag2 directory (e.g. one written by `rosbags`) with
`rosbags`. Each message is published at `start + (log_time - first log_time) / speed`
(sleeping until shortly before its due time, then spinning on the clock), with the header
stamp, frame and pose exactly as recorded. Publishing starts only after every tracking
publisher is matched by a subscriber (the node), so nothing is lost to discovery.

    launch_scripts/netns.sh -- bash -c '. launch_scripts/env.sh && \
        ROS_DOMAIN_ID=7 python3 tests/harness/bag_player.py session.mcap'

Prints one JSON line: messages per topic, the lateness of the publications against their
due times (median, p99, max in ms) and the wall time. Exit 0 when everything was published.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import sys
import time
from pathlib import Path

TRACKING = ("/tracking/pelvis", "/tracking/femur", "/tracking/tibia")


def read_bag(path, topics=TRACKING):
    """[(log_time_ns, topic, (sec, nanosec, frame_id, (px, py, pz), (qx, qy, qz, qw)))], log order."""
    path = Path(path)
    out = []
    if path.is_dir():
        from rosbags.rosbag2 import Reader
        from rosbags.typesys import Stores, get_typestore

        ts = get_typestore(Stores.ROS2_KILTED)
        with Reader(path) as reader:
            conns = [c for c in reader.connections if c.topic in topics]
            for conn, log_time, raw in reader.messages(connections=conns):
                m = ts.deserialize_cdr(raw, conn.msgtype)
                out.append((log_time, conn.topic, _fields(m)))
    else:
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory

        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _s, channel, message, m in reader.iter_decoded_messages(topics=list(topics)):
                out.append((message.log_time, channel.topic, _fields(m)))
    out.sort(key=lambda r: r[0])  # stable: equal log times keep the bag's order
    return out


def _fields(m):
    p, o = m.pose.position, m.pose.orientation
    return (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id,
            (p.x, p.y, p.z), (o.x, o.y, o.z, o.w))


def to_pose_stamped(fields):
    from geometry_msgs.msg import PoseStamped

    sec, nsec, frame, (px, py, pz), (qx, qy, qz, qw) = fields
    m = PoseStamped()
    m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id = sec, nsec, frame
    m.pose.position.x, m.pose.position.y, m.pose.position.z = px, py, pz
    m.pose.orientation.x, m.pose.orientation.y = qx, qy
    m.pose.orientation.z, m.pose.orientation.w = qz, qw
    return m


def play(records, publishers, speed=1.0, spin_margin=0.0015, stop=None):
    """Publishes `records` on `publishers[topic]` at their recorded pace. Returns statistics."""
    msgs = [(t, publishers[topic], to_pose_stamped(f)) for t, topic, f in records]
    if not msgs:
        return {"published": 0}
    t_first = msgs[0][0]
    late = []
    start = time.perf_counter()
    for t, pub, m in msgs:
        if stop is not None and stop():
            break
        due = start + (t - t_first) / 1e9 / speed
        left = due - time.perf_counter()
        if left > spin_margin:
            time.sleep(left - spin_margin)
        while time.perf_counter() < due:
            pass
        pub.publish(m)
        late.append(time.perf_counter() - due)
    wall = time.perf_counter() - start
    s = sorted(late)
    return {
        "published": len(late),
        "wall_s": round(wall, 3),
        "bag_s": round((msgs[-1][0] - t_first) / 1e9, 3),
        "late_ms": {"median": round(1e3 * s[len(s) // 2], 3),
                    "p99": round(1e3 * s[min(len(s) - 1, int(0.99 * len(s)))], 3),
                    "max": round(1e3 * s[-1], 3)},
    }


def tracking_qos(kind):
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                           qos_profile_sensor_data)

    if kind == "sensor":
        return qos_profile_sensor_data
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bag", help=".mcap file or rosbag2 directory")
    ap.add_argument("--speed", type=float, default=1.0)
    ap.add_argument("--qos", choices=("reliable", "sensor"), default="reliable")
    ap.add_argument("--handshake-timeout", type=float, default=15.0)
    ap.add_argument("--linger", type=float, default=0.5, help="s to stay after the last message")
    ap.add_argument("--remap", action="append", default=[], metavar="FROM:=TO")
    args = ap.parse_args()
    names = sorted(n for _, n in socket.if_nameindex())
    if names != ["lo"]:
        sys.exit(f"bag_player: interfaces {names}: run under launch_scripts/netns.sh")
    remap = dict(r.split(":=", 1) for r in args.remap)
    records = read_bag(args.bag)
    import rclpy
    from geometry_msgs.msg import PoseStamped

    rclpy.init()
    node = rclpy.create_node(f"legdh_bag_player_{os.getpid()}")
    summary = {"bag": str(args.bag), "domain": os.environ.get("ROS_DOMAIN_ID"), "ok": False}
    try:
        q = tracking_qos(args.qos)
        pubs = {t: node.create_publisher(PoseStamped, remap.get(t, t), q) for t in TRACKING}
        deadline = time.monotonic() + args.handshake_timeout
        while not all(p.get_subscription_count() > 0 for p in pubs.values()):
            if time.monotonic() > deadline:
                summary["error"] = "no subscriber matched every tracking topic"
                return summary
            time.sleep(0.01)
        time.sleep(0.2)
        summary["per_topic"] = {t: sum(1 for r in records if r[1] == t) for t in TRACKING}
        try:
            summary.update(play(records, pubs, speed=args.speed))
            time.sleep(args.linger)
        except (KeyboardInterrupt, Exception) as e:  # noqa: BLE001 - SIGINT shuts rclpy's context down
            summary["interrupted"] = type(e).__name__
            summary["published"] = -1
        summary["ok"] = summary["published"] == len(records)
        return summary
    finally:
        print(json.dumps(summary), flush=True)
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(0 if main().get("ok") else 1)
