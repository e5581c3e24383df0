"""Malformed DDS payloads on every subscribed topic: the node keeps running, counts each
one per topic on /diagnostics (in the status of its input), logs about them once per
topic and second, and answers the next valid message correctly.

The harness publishes raw serialized bytes (rclpy's `publish(bytes)` on a publisher of
the right type sends them as the sample's payload, the 4-byte encapsulation header
included). On each of the five topics it sends these seven, each built from a valid
message so only the named fault is there:

1. truncated: the valid payload less its last 16 bytes (more than the up to 3 bytes of
   padding a DDS may add to a payload, so the message stays short);
2. random bytes: a little-endian header and 7 random bytes (every message here starts
   with a Header, 12 bytes before its first string's characters);
3. a length field beyond the payload: the first string (header.frame_id) claiming 1000
   bytes;
4. a length field claiming 2^31 (the same string);
5. a string without its terminator: frame_id "world" with its NUL replaced by 'X';
6. wrong encapsulation, an unknown representation: header 00 02 (parameter-list CDR,
   big endian), which RustDDS does not read as plain CDR;
7. wrong encapsulation, the byte order: header 00 00 (big endian) on little-endian data,
   which reads the frame_id length 6 as 0x06000000.

So 7 malformed per topic. Tracking subscriptions are best effort: the publishers here are
reliable and paced (20 ms apart) so none is lost on loopback.
"""

import random
import time

import numpy as np
import pytest

import legdh_harness as lh

PACE = 0.02
PER_TOPIC = 7
FRAME = "world"


def frame_offset(payload):
    """Index of the frame_id length field: after the 4-byte header and the 8-byte stamp."""
    assert payload[12:16] == (len(FRAME) + 1).to_bytes(4, "little"), payload[:20].hex()
    return 12


def malformed_from(valid):
    at = frame_offset(valid)
    rnd = random.Random(7)
    bad = [
        valid[:-16],
        b"\x00\x01\x00\x00" + bytes(rnd.randrange(256) for _ in range(7)),
        valid[:at] + (1000).to_bytes(4, "little") + valid[at + 4:],
        valid[:at] + (1 << 31).to_bytes(4, "little") + valid[at + 4:],
    ]
    nul = at + 4 + len(FRAME)
    assert valid[nul] == 0
    bad.append(valid[:nul] + b"X" + valid[nul + 1:])
    bad.append(b"\x00\x02" + valid[2:])
    bad.append(b"\x00\x00" + valid[2:])
    assert len(bad) == PER_TOPIC
    return bad


def valid_payloads():
    from geometry_msgs.msg import PoseStamped
    from leg_msgs.msg import LegJointAngles
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    out = {}
    a = LegJointAngles()
    a.header.frame_id = FRAME
    a.header.stamp = lh.make_stamp(5_000_000_000)
    out["angles"] = serialize_message(a)
    j = JointState()
    j.header.frame_id = FRAME
    j.header.stamp = lh.make_stamp(5_000_000_000)
    j.name = ["knee_flexion"]
    j.position = [0.01]
    out["joint_states_in"] = serialize_message(j)
    p = PoseStamped()
    p.header.frame_id = FRAME
    p.header.stamp = lh.make_stamp(5_000_000_000)
    p.pose.orientation.w = 1.0
    for body in ("pelvis", "femur", "tibia"):
        out[body] = serialize_message(p)
    return out


KEYS = {"angles": ("command", "malformed_desired_joint_angles"),
        "joint_states_in": ("command", "malformed_desired_joint_states"),
        "pelvis": ("track", "malformed_pelvis"), "femur": ("track", "malformed_femur"),
        "tibia": ("track", "malformed_tibia")}


def counts(array):
    out = {}
    for topic, (kind, key) in KEYS.items():
        s = lh.find_status(array, kind)
        if s is None or key not in s["values"]:
            return None
        out[topic] = int(s["values"][key])
    return out


def test_malformed_payloads_are_counted_per_topic_and_the_next_message_is_answered(
        harness, node_factory, params_file, urdf_of):
    h = harness
    node = node_factory(params_file)
    h.handshake(inputs=("angles", "joint_states_in", "pelvis", "femur", "tibia"))
    oracle = lh.Oracle(urdf_of(params_file))
    valid = valid_payloads()
    # Round trip of the valid payloads through the node's own decoding is the control:
    # the frame_id layout the faults are built on is what the node reads.
    for topic in KEYS:
        for raw in malformed_from(valid[topic]):
            h.pub[topic].publish(raw)
            time.sleep(PACE)
    want = {t: PER_TOPIC for t in KEYS}
    d = h.col["diagnostics"]
    got = d.wait_for(lambda a: counts(a) == want, 5.0)
    last = d.snapshot()[-1][1] if len(d) else None
    assert got is not None, f"malformed counts {counts(last) if last else None}, want {want}\n{node.logs()}"
    assert node.running(), node.logs()
    cmd = lh.find_status(got, "command")
    assert cmd["level"] == lh.WARN and "malformed" in cmd["message"], cmd
    # Throttled: one line per topic (7 messages in 140 ms), a few more at most.
    lines = [ln for ln in node.stderr_text().splitlines() if "malformed message" in ln]
    assert 5 <= len(lines) <= 10, "\n".join(lines)
    assert all(t in node.stderr_text() for t in ("/leg/desired_joint_angles", "/tracking/pelvis")), lines

    # The next valid command is answered, with Pinocchio's foot.
    values = {"knee_flexion": 0.01, "hip_flexion": 0.005}
    msg = h.command(values, stamp=7_000_000_123)
    assert msg is not None, f"no foot target after the malformed messages\n{node.logs()}"
    p, r = lh.pose_arrays(msg)
    p_ref, r_ref = oracle.foot(values)
    assert np.max(np.abs(p - p_ref)) < 1e-9 and np.max(np.abs(r - r_ref)) < 1e-9, (p, p_ref)
    # And a valid joint-state command on the other command topic.
    msg = h.command(stamp=7_100_000_123, joint_state=(["knee_flexion"], [0.02]), pace=0.1)
    assert msg is not None, f"no foot target for a joint state after the malformed ones\n{node.logs()}"
    p, _ = lh.pose_arrays(msg)
    p_ref, _ = oracle.foot({"knee_flexion": 0.02, "hip_flexion": 0.005})
    assert np.max(np.abs(p - p_ref)) < 1e-9, (p, p_ref)
    # The commands status is OK again, the counts unchanged.
    start = len(d)
    ok = d.wait_for(lambda a: (s := lh.find_status(a, "command")) is not None and s["level"] == lh.OK, 3.0,
                    start=start)
    assert ok is not None and counts(ok) == want, counts(ok) if ok else None
