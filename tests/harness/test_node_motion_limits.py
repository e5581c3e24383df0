"""Motion limits: rotation step, speed and angular speed over arrival time, a model
change that would jump the target, an empty JointState.

Every limit is checked against the targets actually published. The step limits bound the
move from the target held now; the speed limits bound every window: a target held until
T s ago may be at most max_foot_step + max_foot_speed * T away (and likewise for the
turn). Each figure a test relies on comes from Pinocchio on the generated URDF, not from
the node.
"""

import math

import numpy as np
import pytest

import legdh_harness as lh

QUIET = 0.4  # s: how long "no foot target" is watched for


@pytest.fixture
def node(harness, node_factory, params_file):
    n = node_factory(params_file)
    harness.handshake(inputs=("angles", "joint_states_in"), outputs=("foot_target", "diagnostics"))
    n.client = lh.param_client(harness)
    return n


@pytest.fixture
def oracle(params_file, urdf_of):
    return lh.Oracle(urdf_of(params_file))


def rejection_after(harness, start, timeout=2.0):
    """last_rejection of the first commands status from /diagnostics message `start` on
    that counts a rejection."""
    s = lh.commands_status(harness, start, lambda s: int(s["values"].get("rejected", "0")) >= 1
                           and s["values"].get("last_rejection"), timeout)
    return s["values"]["last_rejection"] if s else None


check = lh.check_foot


@pytest.mark.parametrize("joint", ["knee_rotation", "hip_rotation"])
def test_a_rotation_only_step_is_refused(harness, node, oracle, joint):
    """Near the straight leg a 0.3 rad tibial or hip rotation turns the foot 0.3 rad about
    the leg's own axis and hardly moves it: max_foot_step cannot see it, the 0.1 rad
    max_foot_rotation_step must."""
    base = {"knee_flexion": 0.001}
    step = dict(base, **{joint: 0.3})
    p0, r0 = oracle.foot(base)
    p1, r1 = oracle.foot(step)
    moved, turned = float(np.linalg.norm(p1 - p0)), lh.rotation_angle(r0, r1)
    assert moved < 0.002 and abs(turned - 0.3) < 0.01, (moved, turned)  # what the test relies on
    check(harness.command(base, stamp=200_000_000_001), oracle, base)
    start = len(harness.col["diagnostics"])
    assert harness.command(step, stamp=200_000_000_002, timeout=QUIET, pace=0.3) is None, \
        f"a {turned:.3f} rad rotation step ({moved * 1e3:.2f} mm) was accepted"
    reason = rejection_after(harness, start)
    assert reason is not None and "max_foot_rotation_step" in reason, reason
    # Within the limit (0.09 rad; 0.09 rad / 0.3 s = 0.3 rad/s < 2 rad/s): accepted.
    ok = dict(base, **{joint: 0.09})
    assert lh.rotation_angle(r0, oracle.foot(ok)[1]) < 0.1
    check(harness.command(ok, stamp=200_000_000_003, pace=0.3), oracle, ok)
    print(f"{joint} 0.3 rad: foot moved {moved * 1e3:.3f} mm, turned {turned:.4f} rad; refused: {reason}")


def two_steps_right_after(harness, oracle, a, b, c, stamp):
    """Sends a (the node's first target), b as soon as a's target is back, then c as soon
    as b's is; returns (c's target or None, the s from b's send to c's). b is one step from
    a; c is judged against a, held until b arrived a few ms before."""
    check(harness.command(a, stamp=stamp), oracle, a)
    t_b = lh.time.monotonic()
    check(harness.command(b, stamp=stamp + 1), oracle, b)
    start = len(harness.col["diagnostics"])
    t_c = lh.time.monotonic()
    got = harness.command(c, stamp=stamp + 2, timeout=QUIET)
    return got, t_c - t_b, start


def test_a_speed_breach_is_refused(harness, node, oracle):
    """A, then B 19 mm from it (one step, accepted at once), then right after C 19 mm
    further: 38 mm from A, which was held until under 30 ms before, more than 20 mm +
    0.5 m/s * 30 ms = 35 mm. The same C 0.3 s later is accepted."""
    a = {"knee_flexion": 0.001}
    th = 2 * math.asin(0.0095 / 0.825)  # hip flexion moving the foot 19 mm along a chord
    b = dict(a, hip_flexion=th)
    c = dict(a, hip_flexion=2 * th)
    (pa, ra), (pb, rb), (pc, _) = oracle.foot(a), oracle.foot(b), oracle.foot(c)
    d, d2 = float(np.linalg.norm(pb - pa)), float(np.linalg.norm(pc - pa))
    assert 0.018 < d < 0.020 and 0.037 < d2 < 0.039 and lh.rotation_angle(ra, rb) < 0.03, (d, d2)
    got, gap, start = two_steps_right_after(harness, oracle, a, b, c, 201_000_000_001)
    assert gap < 0.030, f"the harness took {gap * 1e3:.1f} ms between B and C (needs < 30 ms)"
    assert got is None, f"{d2 * 1e3:.1f} mm from A {gap * 1e3:.1f} ms after A's hold ended was accepted"
    reason = rejection_after(harness, start)
    assert reason is not None and "max_foot_speed" in reason, reason
    check(harness.command(c, stamp=201_000_000_004, pace=0.3), oracle, c)
    print(f"{d2 * 1e3:.1f} mm from A {gap * 1e3:.1f} ms after B: refused: {reason}")


def test_an_angular_speed_breach_is_refused(harness, node, oracle):
    """0.09 rad of tibial rotation (one rotation step), then right after 0.18 rad: 0.18 rad
    from the first target, held until under 30 ms before, more than 0.1 + 2 rad/s * 0.03 s
    = 0.16 rad. The foot itself does not move."""
    a = {"knee_flexion": 0.001}
    b = dict(a, knee_rotation=0.09)
    c = dict(a, knee_rotation=0.18)
    (pa, ra), (pb, rb), (_, rc) = oracle.foot(a), oracle.foot(b), oracle.foot(c)
    assert np.linalg.norm(pb - pa) < 0.001 and abs(lh.rotation_angle(ra, rb) - 0.09) < 0.005
    assert abs(lh.rotation_angle(ra, rc) - 0.18) < 0.005
    got, gap, start = two_steps_right_after(harness, oracle, a, b, c, 202_000_000_001)
    assert gap < 0.030, f"the harness took {gap * 1e3:.1f} ms between B and C (needs < 30 ms)"
    assert got is None, f"0.18 rad {gap * 1e3:.1f} ms after the first target's hold ended was accepted"
    reason = rejection_after(harness, start)
    assert reason is not None and "max_foot_angular_speed" in reason, reason
    check(harness.command(c, stamp=202_000_000_004, pace=0.3), oracle, c)


def param(name, value):
    from rclpy.parameter import Parameter

    return Parameter(name, value=value)


def test_a_model_change_does_not_jump_the_target(harness, node, oracle, tmp_path, urdf_of):
    """femur_length 0.453 -> 0.60 moved the next target of the same command by 147 mm. Now
    the change is accepted, the next target is checked against the last one published, so
    the same command gives no target (held by max_foot_step); with the femur back at 0.453
    the command is answered again."""
    cmd = {"knee_flexion": 0.01}
    first = harness.command(cmd, stamp=203_000_000_001)
    check(first, oracle, cmd)
    p_last = lh.pose_arrays(first)[0]
    (res,) = lh.set_params(node.client, [param("patient.femur_length", 0.60)])
    assert res.successful, res.reason
    assert lh.get_params(node.client, ["patient.femur_length"]) == [0.60]
    long = lh.Oracle(urdf_of(lh.write_params(tmp_path / "f60.yaml", "    patient: {femur_length: 0.60}\n")))
    jump = float(np.linalg.norm(long.foot(cmd)[0] - p_last))
    assert abs(jump - 0.147) < 0.001, jump
    targets = harness.col["foot_target"]
    n0 = len(targets)
    start = len(harness.col["diagnostics"])
    # 0.6 s after the last target: 147 mm / 0.6 s = 0.25 m/s, so only the step limit can refuse.
    got = harness.command(cmd, stamp=203_000_000_002, timeout=QUIET, pace=0.6)
    reason = rejection_after(harness, start)
    for k, near in enumerate(({"knee_flexion": 0.012}, {"knee_flexion": 0.008, "hip_flexion": 0.005})):
        harness.command(near, stamp=203_000_000_010 + k, timeout=QUIET, pace=0.2)
    jumps = [float(np.linalg.norm(lh.pose_arrays(m)[0] - p_last)) for m in targets.msgs(n0)]
    assert all(j <= 0.02 for j in jumps), f"targets {[f'{j * 1e3:.1f} mm' for j in jumps]} from the last published"
    assert got is None, "the same command after femur 0.453 -> 0.60 was answered"
    assert reason is not None and "max_foot_step" in reason, reason
    (res,) = lh.set_params(node.client, [param("patient.femur_length", 0.453)])
    assert res.successful, res.reason
    check(harness.command(cmd, stamp=203_000_000_003, pace=0.3), oracle, cmd)


def test_an_empty_joint_state_is_refused(harness, node, oracle):
    """An empty JointState re-published the last target as a new accepted command."""
    cmd = {"knee_flexion": 0.01}
    check(harness.command(cmd, stamp=204_000_000_001), oracle, cmd)
    start = len(harness.col["diagnostics"])
    got = harness.command(stamp=204_000_000_002, joint_state=([], []), timeout=QUIET, pace=0.1)
    assert got is None, "an empty JointState gave a foot target"
    reason = rejection_after(harness, start)
    assert reason is not None and "name" in reason, reason
    # Still answering JointState commands that name something.
    msg = harness.command(stamp=204_000_000_003, joint_state=(["knee_flexion"], [0.012]), pace=0.1)
    check(msg, oracle, {"knee_flexion": 0.012})


def test_a_held_pose_is_answered_every_time(harness, node, oracle):
    """A controller holding a pose sends the same command again and again: zero motion, so
    every repeat must be answered. (The angle between two equal orientations computed as
    acos((trace(R_a^T R_b) - 1) / 2) is NaN whenever rounding puts the trace above 3,
    for about a quarter of all poses; a NaN angle must not read as a breach.) 40 poses of
    a slow random walk, each sent three times, 25 ms apart (5 mm, 0.02 rad per new pose:
    0.2 m/s and 0.8 rad/s at most)."""
    poses = lh.random_walk(oracle, np.random.default_rng(9), 40, max_step=0.005, max_turn=0.02)
    refused = []
    k = 0
    for i, values in enumerate(poses):
        for rep in range(3):
            k += 1
            msg = harness.command(values, stamp=205_000_000_000 + k, timeout=1.0, pace=0.025)
            if msg is None:
                refused.append((i, rep))
            else:
                check(msg, oracle, values)
    if refused:
        diag = harness.col["diagnostics"].msgs()
        s = lh.find_status(diag[-1], "command") if diag else None
        pytest.fail(f"{len(refused)} of {3 * len(poses)} commands refused (pose, repeat): {refused[:10]}; "
                    f"last rejection: {s and s['values'].get('last_rejection')}")
