#!/usr/bin/env python3
"""Prints what Fast DDS logs at Warning level while rclpy sets up one node (pub + sub).

Fast DDS logs only errors by default; this raises its verbosity to Warning first (the C++
eprosima::fastdds::dds::Log::SetVerbosity, through ctypes), so problems with the XML profile
in FASTDDS_DEFAULT_PROFILES_FILE (unknown tags, deprecated options) show up. Run it inside
launch_scripts/netns.sh with launch_scripts/env.sh sourced; test_smoke.py compares a run with
the profile against one without.
"""

import ctypes
import glob
import os
import socket
import sys
import time

if sorted(name for _, name in socket.if_nameindex()) != ["lo"]:
    sys.exit("fastdds_warnings: not in a loopback-only namespace; run under launch_scripts/netns.sh")

libs = sorted(glob.glob(os.path.join(sys.prefix, "lib", "libfastdds.so.*")))
if not libs:
    sys.exit(f"fastdds_warnings: no libfastdds.so.* in {sys.prefix}/lib")
fastdds = ctypes.CDLL(libs[0], mode=ctypes.RTLD_GLOBAL)
WARNING = 1  # enum Log::Kind { Error, Warning, Info }
fastdds._ZN8eprosima7fastdds3dds3Log12SetVerbosityENS2_4KindE(WARNING)

import rclpy  # noqa: E402
from leg_msgs.msg import LegJointAngles  # noqa: E402

rclpy.init()
node = rclpy.create_node(f"legdh_fastdds_warnings_{os.getpid()}")
got = []
topic = f"/legdh_warnings_{os.getpid()}"
pub = node.create_publisher(LegJointAngles, topic, 10)
node.create_subscription(LegJointAngles, topic, got.append, 10)
deadline = time.monotonic() + 10
while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
    rclpy.spin_once(node, timeout_sec=0.01)
pub.publish(LegJointAngles(knee_flexion=1.0))
while not got and time.monotonic() < deadline:
    rclpy.spin_once(node, timeout_sec=0.01)
node.destroy_node()
rclpy.try_shutdown()
sys.stdout.flush()
print(f"fastdds_warnings: received {len(got)}", flush=True)
sys.exit(0 if got else 1)
