#!/usr/bin/env python3
"""The baseline a user would otherwise write: an rclpy node doing the leg's DH FK in numpy.

Subscribes leg_msgs/msg/LegJointAngles, computes the foot pose with the same DH chain as
leg_dh (docs/model.md's table, q = q0 + S * anat, T_pelvis_W = Rz(-pi/2)) and publishes a
geometry_msgs/msg/PoseStamped in frame `pelvis`, stamped with the command's stamp. Same QoS as
the node (reliable, volatile, keep-last DEPTH). It rejects non-finite commands and nothing
else (no limits, no procedures, no step limit): a baseline, not a safe node.

Run it inside a loopback-only namespace (launch_scripts/netns.sh), with the ROS environment:

    python3 tests/bench/rclpy_echo_fk.py --in /echo/desired_joint_angles --out /echo/foot_target

It prints `ready` on stdout once its endpoints exist and exits 0 on SIGINT/SIGTERM.
"""

import argparse
import math
import os
import socket
import sys

import numpy as np

H = math.pi / 2
JOINTS = (
    "body_align", "hip_flexion", "hip_adduction", "hip_rotation", "knee_flexion",
    "knee_sliding", "knee_varus", "knee_medial", "knee_gap", "knee_rotation",
)
Q0 = np.array([0, H, H, H, H, 0, 0, 0, 0, -H])
S = np.array([1, 1, 1, -1, 1, 1, 1, 1, 1, -1], dtype=float)
PRISMATIC = (True, False, False, False, False, True, False, True, True, False)
# Fixed (theta or d, a, alpha) per link; the variable is d for prismatic links, theta else.
THETA_FIXED = (H, None, None, None, None, 0.0, None, -H, 0.0, None)
ALPHA = (H, H, -H, -H, -H, 0.0, H, H, 0.0, 0.0)


def dh(theta, d, a, alpha):
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array([
        [ct, -st * ca, st * sa, a * ct],
        [st, ct * ca, -ct * sa, a * st],
        [0.0, sa, ca, d],
        [0.0, 0.0, 0.0, 1.0],
    ])


PELVIS_FROM_W = np.array([[0.0, 1.0, 0.0, 0.0], [-1.0, 0.0, 0.0, 0.0],
                          [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])  # Rz(-pi/2)
MIRROR = np.diag([-1.0, 1.0, 1.0, 1.0])


def foot_pose(anat, femur_length=0.453, tibia_length=0.372, side="right"):
    """4x4 pose of the foot (ankle center, DH frame 10) in the URDF root `pelvis`."""
    q = Q0 + S * np.asarray(anat, dtype=float)
    t = np.eye(4)
    for i in range(10):
        if PRISMATIC[i]:
            theta, d = THETA_FIXED[i], q[i]
        else:
            theta, d = q[i], 0.0
        if i == 3:
            d = femur_length
        elif i == 9:
            d = tibia_length
        t = t @ dh(theta, d, 0.0, ALPHA[i])
    if side == "left":
        t = MIRROR @ t @ MIRROR
    return PELVIS_FROM_W @ t


def quat_from_matrix(r):
    """(x, y, z, w) of a proper rotation matrix (Shepperd's method)."""
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        return ((r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s)
    if r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2
        return (0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s)
    if r[1, 1] > r[2, 2]:
        s = math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2
        return ((r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s)
    s = math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2
    return ((r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s, (r[1, 0] - r[0, 1]) / s)


def require_loopback_namespace():
    names = sorted(n for _, n in socket.if_nameindex())
    if names != ["lo"]:
        sys.stderr.write(f"rclpy_echo_fk: interfaces {names}: run under launch_scripts/netns.sh\n")
        sys.exit(3)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--in", dest="topic_in", default="/leg/desired_joint_angles")
    ap.add_argument("--out", dest="topic_out", default="/leg/foot_target")
    ap.add_argument("--depth", type=int, default=10)
    ap.add_argument("--femur-length", type=float, default=0.453)
    ap.add_argument("--tibia-length", type=float, default=0.372)
    ap.add_argument("--side", choices=("right", "left"), default="right")
    args = ap.parse_args()
    require_loopback_namespace()

    import rclpy
    from geometry_msgs.msg import PoseStamped
    from leg_msgs.msg import LegJointAngles
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=args.depth,
                     reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
    rclpy.init()
    node = rclpy.create_node(f"legdh_echo_fk_{os.getpid()}")
    pub = node.create_publisher(PoseStamped, args.topic_out, qos)

    def on_cmd(msg):
        anat = [getattr(msg, j) for j in JOINTS]
        if not all(math.isfinite(v) for v in anat):
            return
        t = foot_pose(anat, args.femur_length, args.tibia_length, args.side)
        out = PoseStamped()
        out.header.stamp = msg.header.stamp
        if out.header.stamp.sec == 0 and out.header.stamp.nanosec == 0:
            out.header.stamp = node.get_clock().now().to_msg()
        out.header.frame_id = "pelvis"
        out.pose.position.x, out.pose.position.y, out.pose.position.z = (float(v) for v in t[:3, 3])
        qx, qy, qz, qw = quat_from_matrix(t[:3, :3])
        out.pose.orientation.x, out.pose.orientation.y = float(qx), float(qy)
        out.pose.orientation.z, out.pose.orientation.w = float(qz), float(qw)
        pub.publish(out)

    node.create_subscription(LegJointAngles, args.topic_in, on_cmd, qos)
    print("ready", flush=True)
    # rclpy's default signal handlers (SIGINT and SIGTERM) shut the context down.
    from rclpy.executors import ExternalShutdownException
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()

if __name__ == "__main__":
    main()
