#!/usr/bin/env python3
"""Measures how often a reliable rclpy writer sends RTPS HEARTBEATs (the XML profile's 50 ms).

Inside a loopback-only namespace (launch_scripts/netns.sh, root for the packet socket):
a subscriber process is started and matched, then stopped with SIGSTOP so it cannot
acknowledge; the publisher sends one reliable LegJointAngles and, for --seconds, a packet
socket on lo counts the HEARTBEAT submessages sent by user (non-builtin) writers. The
subscriber is continued and killed by pid at the end whatever happens. Prints one JSON line:
{"heartbeats": N, "seconds": S, "per_second": R}.
"""

import argparse
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import threading
import time

ETH_P_ALL = 0x0003
PACKET_OUTGOING = 4
HEARTBEAT = 0x07


def user_heartbeats(frame):
    """Counts HEARTBEAT submessages from user writers in one lo frame (Ethernet, IPv4, UDP)."""
    if len(frame) < 14 + 20 + 8 + 20 or frame[12:14] != b"\x08\x00":
        return 0
    ip = frame[14:]
    ihl = (ip[0] & 0x0F) * 4
    if ip[9] != 17:  # UDP
        return 0
    rtps = ip[ihl + 8:]
    if rtps[:4] != b"RTPS":
        return 0
    n, off = 0, 20
    while off + 4 <= len(rtps):
        sub_id, flags = rtps[off], rtps[off + 1]
        length = struct.unpack("<H" if flags & 1 else ">H", rtps[off + 2:off + 4])[0]
        body = rtps[off + 4:off + 4 + length]
        # HEARTBEAT body: readerId(4) writerId(4) ...; entity kind 0x02/0x03 = user writer.
        if sub_id == HEARTBEAT and len(body) >= 8 and body[7] in (0x02, 0x03):
            n += 1
        if length == 0:
            break
        off += 4 + length
    return n


def sniff(stop, counter):
    s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ALL))
    s.bind(("lo", 0))
    s.settimeout(0.1)
    try:
        while not stop.is_set():
            try:
                frame, addr = s.recvfrom(65535)
            except socket.timeout:
                continue
            if addr[2] == PACKET_OUTGOING and counter["on"]:
                counter["n"] += user_heartbeats(frame)
    finally:
        s.close()


def run_sub(topic):
    import rclpy
    from leg_msgs.msg import LegJointAngles
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    rclpy.init()
    node = rclpy.create_node(f"legdh_hb_sub_{os.getpid()}")
    node.create_subscription(LegJointAngles, topic, lambda m: None,
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    print("ready", flush=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("role", nargs="?", choices=("sub",))
    ap.add_argument("--topic", default=f"/legdh_hb_{os.getpid()}")
    ap.add_argument("--seconds", type=float, default=2.0)
    args = ap.parse_args()
    if sorted(n for _, n in socket.if_nameindex()) != ["lo"]:
        sys.exit("heartbeat_probe: not in a loopback-only namespace; run under launch_scripts/netns.sh")
    if args.role == "sub":
        run_sub(args.topic)
        return

    import rclpy
    from leg_msgs.msg import LegJointAngles
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    stop, counter = threading.Event(), {"n": 0, "on": False}
    sniffer = threading.Thread(target=sniff, args=(stop, counter), daemon=True)
    sniffer.start()
    sub = subprocess.Popen([sys.executable, __file__, "sub", "--topic", args.topic],
                           stdout=subprocess.PIPE, text=True)
    rclpy.init()
    node = rclpy.create_node(f"legdh_hb_pub_{os.getpid()}")
    try:
        assert sub.stdout.readline().strip() == "ready"
        pub = node.create_publisher(LegJointAngles, args.topic,
                                    QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        deadline = time.monotonic() + 20
        while pub.get_subscription_count() == 0:
            if time.monotonic() > deadline:
                sys.exit("heartbeat_probe: no subscriber matched")
            rclpy.spin_once(node, timeout_sec=0.01)
        time.sleep(0.5)  # let discovery traffic settle
        os.kill(sub.pid, signal.SIGSTOP)  # it can no longer acknowledge
        counter["on"] = True
        pub.publish(LegJointAngles(knee_flexion=1.0))
        t0 = time.monotonic()
        while time.monotonic() - t0 < args.seconds:
            rclpy.spin_once(node, timeout_sec=0.05)
        counter["on"] = False
        n = counter["n"]
        print(json.dumps({"heartbeats": n, "seconds": args.seconds,
                          "per_second": round(n / args.seconds, 2)}), flush=True)
    finally:
        stop.set()
        if sub.poll() is None:
            os.kill(sub.pid, signal.SIGCONT)
            sub.kill()
        sub.wait(timeout=10)
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
