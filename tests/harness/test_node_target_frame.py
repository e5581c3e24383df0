"""One declared frame for foot targets: `foot_target_frame`.

- Default `pelvis` (the URDF root): every target is in `pelvis`, whether or not the pelvis
  is tracked (targets once came in the tracker's frame while the pelvis was
  fresh and in `pelvis` otherwise, so one pelvis sample flipped the frame).
- A tracker frame (`world` here): a target needs a fresh pelvis pose in that frame; without
  one there is no target and a WARN says "pelvis tracking is stale". The limits are checked
  in that frame, so a pelvis outlier (100 m, 180 deg) cannot jump the target.

The tracker is synthetic (legdh_harness.SyntheticTracker): body poses that agree exactly
with Pinocchio's model at the commanded joint values, so the measured foot and the command
coincide and the expected targets are Pinocchio's, carried by the pelvis pose.
"""

import math

import numpy as np
import pytest

import legdh_harness as lh

QUIET = 0.4
PACE = 0.2


rot = lh.axis_rotation
# The pelvis body in the tracker: 1.2 m up, turned 0.7 rad about a skew axis.
PELVIS = lh.homogeneous(rot([0.3, 0.5, 0.8], 0.7), np.array([0.4, -0.2, 1.2]))
# 1.5 m away and turned 180 deg, inside tracking.workspace_radius (5 m): one outlier
# sample only the motion limits can refuse.
OUTLIER = lh.homogeneous(rot([0.0, 0.0, 1.0], math.pi) @ rot([0.3, 0.5, 0.8], 0.7), np.array([1.9, -0.2, 1.2]))
# 100 m away: refused as a pose before it is taken, so the good pelvis stays the fresh one.
FAR = lh.homogeneous(rot([0.3, 0.5, 0.8], 0.7), np.array([100.4, -0.2, 1.2]))


@pytest.fixture
def oracle(params_file, urdf_of):
    return lh.Oracle(urdf_of(params_file))


def start(harness, node_factory, params_file, *extra):
    node = node_factory(params_file, extra_args=tuple(extra))
    harness.handshake(inputs=("angles", "pelvis", "femur", "tibia"),
                      outputs=("foot_target", "diagnostics", "model_error"))
    return node


def fresh(harness, n_before, timeout=3.0):
    """Until a model_error after index n_before: the node has the tracker's poses."""
    assert harness.col["model_error"].wait_count(n_before + 2, timeout) >= n_before + 2, "no model_error"


def rejection(harness, start_idx, timeout=2.0):
    s = lh.commands_status(harness, start_idx, lambda s: int(s["values"].get("rejected", "0")) >= 1
                           and s["values"].get("last_rejection"), timeout)
    return s


def check_pelvis(msg, oracle, values):
    assert msg is not None, f"no foot target for {values}"
    assert msg.header.frame_id == "pelvis", f"target in {msg.header.frame_id!r}, not 'pelvis'"
    p, r = lh.pose_arrays(msg)
    p_ref, r_ref = oracle.foot(values)
    assert np.max(np.abs(p - p_ref)) < 1e-9 and np.max(np.abs(r - r_ref)) < 1e-9, (p, p_ref)


def check_world(msg, tracker, values):
    assert msg is not None, f"no foot target for {values}"
    assert msg.header.frame_id == "world", f"target in {msg.header.frame_id!r}, not 'world'"
    p, r = lh.pose_arrays(msg)
    want = tracker.foot_in_tracker(values)
    dp, dr = np.max(np.abs(p - want[:3, 3])), np.max(np.abs(r - want[:3, :3]))
    assert dp < 1e-9 and dr < 1e-9, f"|dp| {dp:.2e} m, |dR| {dr:.2e}: {p} vs {want[:3, 3]}"


def test_targets_stay_in_pelvis_while_pelvis_tracking_comes_and_goes(harness, node_factory, params_file, oracle):
    start(harness, node_factory, params_file)
    st = lh.SyntheticTracker(oracle, PELVIS)
    q = [{"knee_flexion": 0.01 + 0.002 * k} for k in range(5)]
    me = harness.col["model_error"]
    with lh.TrackerThread(harness, st, q[0]) as tr:
        fresh(harness, 0)
        check_pelvis(harness.command(q[0], stamp=300_000_000_001), oracle, q[0])
        tr.values = q[1]
        check_pelvis(harness.command(q[1], stamp=300_000_000_002, pace=PACE), oracle, q[1])
    lh.time.sleep(0.2)  # past tracking_timeout (50 ms): the pelvis is stale
    check_pelvis(harness.command(q[2], stamp=300_000_000_003, pace=PACE), oracle, q[2])
    # One pelvis sample alone (an outlier, fresh): the frame stays.
    now = harness.node.get_clock().now().nanoseconds
    harness.pub["pelvis"].publish(lh.SyntheticTracker(oracle, OUTLIER).messages(q[2], now)["pelvis"])
    lh.time.sleep(0.01)
    check_pelvis(harness.command(q[3], stamp=300_000_000_004, pace=PACE), oracle, q[3])
    n = len(me)
    with lh.TrackerThread(harness, st, q[4]):
        fresh(harness, n)
        check_pelvis(harness.command(q[4], stamp=300_000_000_005, pace=PACE), oracle, q[4])


def test_a_tracker_frame_target_needs_a_fresh_pelvis_pose(harness, node_factory, params_file, oracle):
    node = start(harness, node_factory, params_file, "-p", "foot_target_frame:=world")
    rosout = lh.rosout_collector(harness, lh.NODE_NAME)
    st = lh.SyntheticTracker(oracle, PELVIS, frame_id="world")
    q = [{"knee_flexion": 0.01 + 0.002 * k} for k in range(5)]
    # No pelvis pose at all: no target, a WARN naming foot_target_frame, why, on /diagnostics
    # and /rosout. Never a silent fall-back to `pelvis`.
    d0 = len(harness.col["diagnostics"])
    assert harness.command(q[0], stamp=301_000_000_001, timeout=QUIET) is None, \
        "a target without any pelvis pose (foot_target_frame world)"
    s = rejection(harness, d0)
    assert s is not None, f"no rejection on /diagnostics\n{node.logs()}"
    assert s["level"] == lh.WARN, s
    reason = s["values"]["last_rejection"]
    assert "foot_target_frame" in reason and "pelvis tracking is stale" in reason, reason
    log = rosout.wait_for(lambda m: "pelvis tracking is stale" in m.msg, 2.0)
    assert log is not None and log.level == 30, [m.msg for m in rosout.msgs()]
    # Fresh pelvis (with femur and tibia): targets in `world`, Pinocchio carried by the pelvis pose.
    with lh.TrackerThread(harness, st, q[1]) as tr:
        fresh(harness, 0)
        check_world(harness.command(q[1], stamp=301_000_000_002, pace=PACE), st, q[1])
        tr.values = q[2]
        check_world(harness.command(q[2], stamp=301_000_000_003, pace=PACE), st, q[2])
    # Stale again: no target.
    lh.time.sleep(0.2)
    assert harness.command(q[3], stamp=301_000_000_004, timeout=QUIET, pace=PACE) is None, \
        "a target in 'world' from a stale pelvis pose"
    # A fresh pelvis pose in another frame is not the declared one: no target either.
    cam = lh.SyntheticTracker(oracle, PELVIS, frame_id="camera")
    with lh.TrackerThread(harness, cam, q[3]):
        lh.time.sleep(0.15)
        got = harness.command(q[3], stamp=301_000_000_005, timeout=QUIET, pace=PACE)
    assert got is None, f"a target from a pelvis pose in 'camera': {got.header.frame_id if got else ''}"
    assert node.running()


def test_a_pelvis_outlier_does_not_jump_the_target(harness, node_factory, params_file, oracle):
    """One pelvis pose 1.5 m away and turned 180 deg would move the next target by 1.5 m. In
    the published frame the step limit sees it: no target; the next good pelvis pose and a
    small step are answered again, near the last published target. One 100 m away is not
    even taken (outside tracking.workspace_radius): the next command is placed with the
    good pelvis."""
    node = start(harness, node_factory, params_file, "-p", "foot_target_frame:=world",
                 "-p", "tracking_timeout:=0.5")
    st = lh.SyntheticTracker(oracle, PELVIS, frame_id="world")
    bad = lh.SyntheticTracker(oracle, OUTLIER, frame_id="world")
    q1, q2, q3 = {"knee_flexion": 0.01}, {"knee_flexion": 0.011}, {"knee_flexion": 0.012}
    with lh.TrackerThread(harness, st, q1):
        fresh(harness, 0)
        first = harness.command(q1, stamp=302_000_000_001)
        check_world(first, st, q1)
    lh.time.sleep(0.05)
    now = harness.node.get_clock().now().nanoseconds
    harness.pub["pelvis"].publish(bad.messages(q2, now)["pelvis"])  # the newest pelvis pose, fresh for 0.5 s
    lh.time.sleep(0.02)
    d0 = len(harness.col["diagnostics"])
    got = harness.command(q2, stamp=302_000_000_002, timeout=QUIET, pace=0.3)
    assert got is None, (f"the outlier pelvis moved the target by "
                         f"{np.linalg.norm(lh.pose_arrays(got)[0] - lh.pose_arrays(first)[0]):.1f} m")
    s = rejection(harness, d0)
    assert s is not None, node.logs()
    reason = s["values"]["last_rejection"]
    assert any(k in reason for k in ("max_foot_step", "max_foot_rotation_step", "max_foot_speed",
                                     "max_foot_angular_speed")), reason
    print(f"outlier pelvis: refused: {reason}")
    n = len(harness.col["model_error"])
    with lh.TrackerThread(harness, st, q3):
        fresh(harness, n)
        msg = harness.command(q3, stamp=302_000_000_003, pace=PACE)
    check_world(msg, st, q3)
    assert np.linalg.norm(lh.pose_arrays(msg)[0] - lh.pose_arrays(first)[0]) < 0.02
    far = lh.SyntheticTracker(oracle, FAR, frame_id="world")
    with lh.TrackerThread(harness, st, q3):
        fresh(harness, len(harness.col["model_error"]))
        now = harness.node.get_clock().now().nanoseconds
        harness.pub["pelvis"].publish(far.messages(q3, now)["pelvis"])
        lh.time.sleep(0.02)
        msg = harness.command(q3, stamp=302_000_000_004, pace=PACE)
    check_world(msg, st, q3)
