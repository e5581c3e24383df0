"""Desired angles -> /leg/foot_target equals Pinocchio's FK on the generated URDF (1e-9 m).

No tracking runs, so the foot target is in the URDF root `pelvis` and is compared against
Pinocchio's `foot` frame directly. The commands are a random walk from the straight leg
through the default limits in steps that move the foot at most 15 mm and turn it at most
0.05 rad (Pinocchio decides), below the node's max_foot_step (20 mm) and
max_foot_rotation_step (0.1 rad), so every command must be answered. The node's speed
limits judge commands by arrival time, so the walk is paced (one command per 20 ms: at most
0.75 m/s and 2.5 rad/s) and run with max_foot_speed and max_foot_angular_speed at the top
of their ranges (2 m/s, 10 rad/s): this test is about the FK, test_node_motion_limits.py
about the limits. Each command has a unique stamp and the answer is matched by it (the
node stamps the target with the command's).
"""

import numpy as np

import legdh_harness as lh

TOL = 1e-9
COUNT = 300
MAX_STEP = 0.015
MAX_TURN = 0.05
PACE = 0.02
FAST = ("-p", "max_foot_speed:=2.0", "-p", "max_foot_angular_speed:=10.0")


def check_target(msg, oracle, values, tol=TOL):
    assert msg is not None
    assert msg.header.frame_id == "pelvis", msg.header.frame_id
    p, r = lh.pose_arrays(msg)
    p_ref, r_ref = oracle.foot(values)
    dp = float(np.max(np.abs(p - p_ref)))
    dr = float(np.max(np.abs(r - r_ref)))
    assert dp < tol and dr < tol, f"|dp| {dp:.3e} m, |dR| {dr:.3e} for {values}"
    return dp, dr


def test_foot_target_matches_pinocchio_over_a_random_walk(harness, node_factory, params_file, urdf_of):
    node = node_factory(params_file, extra_args=FAST)
    harness.handshake()
    oracle = lh.Oracle(urdf_of(params_file))
    cmds = lh.random_walk(oracle, np.random.default_rng(4), COUNT, max_step=MAX_STEP, max_turn=MAX_TURN)
    worst_p = worst_r = 0.0
    for i, values in enumerate(cmds):
        stamp = 1_000_000_000 * (1000 + i) + 123
        msg = harness.command(values, stamp=stamp, pace=PACE)
        assert msg is not None, f"command {i} got no foot_target within 3 s: {values}\n{node.logs()}"
        dp, dr = check_target(msg, oracle, values)
        worst_p, worst_r = max(worst_p, dp), max(worst_r, dr)
    print(f"{COUNT} commands: worst |p - pinocchio| {worst_p:.2e} m, |R - pinocchio| {worst_r:.2e}")
    assert node.running()


def test_joint_state_commands_keep_unnamed_joints(harness, node_factory, params_file, urdf_of):
    """/leg/desired_joint_states by canonical name; joints not named keep their last value.
    Steps of at most 15 mm and 0.08 rad, 0.1 s apart (max_foot_speed 0.5 m/s and
    max_foot_angular_speed 2 rad/s at their defaults)."""
    node_factory(params_file)
    harness.handshake(inputs=("angles", "joint_states_in"))
    oracle = lh.Oracle(urdf_of(params_file))
    state = dict.fromkeys(lh.JOINTS, 0.0)
    steps = [
        (["knee_flexion"], [0.02]),
        (["hip_flexion", "knee_flexion"], [0.01, 0.04]),
        (["hip_adduction"], [-0.01]),
        (["knee_rotation", "knee_gap", "knee_sliding"], [0.08, 0.001, 0.003]),
        (["knee_flexion"], [0.06]),
    ]
    for i, (names, positions) in enumerate(steps):
        state.update(zip(names, positions))
        stamp = 2_000_000_000_000 + i
        msg = harness.command(stamp=stamp, joint_state=(names, positions), pace=0.1)
        assert msg is not None, f"joint state {i} ({names}) got no foot_target"
        check_target(msg, oracle, state)
    # A LegJointAngles command sets every joint; a later JointState starts from it.
    full = dict(state, hip_flexion=0.015, knee_flexion=0.05)
    check_target(harness.command(full, stamp=2_000_000_000_100, pace=0.1), oracle, full)
    state = dict(full, knee_varus=0.01)
    msg = harness.command(stamp=2_000_000_000_101, joint_state=(["knee_varus"], [0.01]), pace=0.1)
    check_target(msg, oracle, state)


def test_a_zero_stamp_is_refused(harness, node_factory, params_file):
    """A command that was never stamped cannot be judged against its arrival: refused,
    counted, no target."""
    from builtin_interfaces.msg import Time

    node_factory(params_file)
    harness.handshake(outputs=("foot_target", "diagnostics"))
    start = len(harness.col["foot_target"])
    dstart = len(harness.col["diagnostics"])
    harness.send_angles({"knee_flexion": 0.01}, stamp=Time())
    s = lh.commands_status(harness, dstart, lambda s: int(s["values"].get("rejected", "0")) >= 1, 3.0)
    assert s is not None and "header.stamp" in s["values"].get("last_rejection", ""), s
    assert len(harness.col["foot_target"]) == start, "a zero-stamped command gave a target"
