#!/usr/bin/env python3
"""A reliable /leg/foot_target subscriber in its own process, for the back-pressure test.

It prints `matched` once the node's publisher is matched and `got N` for each sample, so
the test knows the node's writer counts it as a reader; the test then SIGSTOPs it, and a
stopped process acknowledges nothing, which is what a hung controller looks like to the
node's reliable writer. ROS_DOMAIN_ID (and the Fast DDS profile) come from the environment.
"""

import sys

import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

TOPIC = sys.argv[1] if len(sys.argv) > 1 else "/leg/foot_target"


def main():
    rclpy.init()
    node = rclpy.create_node("stalled_foot_target_subscriber")
    got = 0

    def on_msg(_msg):
        nonlocal got
        got += 1
        print(f"got {got}", flush=True)

    qos = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
    sub = node.create_subscription(PoseStamped, TOPIC, on_msg, qos)
    said = False
    try:
        while rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0.05)
            if not said and sub.get_publisher_count() > 0:
                print("matched", flush=True)
                said = True
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass


if __name__ == "__main__":
    main()
