"""Desired angles -> /leg/foot_target equals Pinocchio's FK on the generated URDF (1e-9 m).

No tracking runs, so the foot target is in the URDF root `pelvis` and is compared against
Pinocchio's `foot` frame directly. The commands are a random walk from the straight leg
through the default limits in steps that move the foot at most 15 mm (Pinocchio decides),
below the node's 20 mm max_foot_step, so every command must be answered. Each command has a
unique stamp and the answer is matched by it (the node stamps the target with the command's).
"""

import numpy as np

import legdh_harness as lh

TOL = 1e-9
COUNT = 300
MAX_STEP = 0.015


def random_walk(oracle, rng, count, max_step=MAX_STEP, margin=0.95, free=lh.JOINTS):
    lo, hi = oracle.limits()
    lo = np.array([lo[j] * margin if j in free else 0.0 for j in lh.JOINTS])
    hi = np.array([hi[j] * margin if j in free else 0.0 for j in lh.JOINTS])
    cur = np.zeros(len(lh.JOINTS))
    cur_foot = oracle.foot(dict(zip(lh.JOINTS, cur)))[0]
    out = []
    while len(out) < count:
        goal = rng.uniform(lo, hi)
        n = 1
        while True:  # fewest equal substeps whose every foot step is below max_step
            path = [cur + (goal - cur) * (k / n) for k in range(1, n + 1)]
            feet = [oracle.foot(dict(zip(lh.JOINTS, p)))[0] for p in path]
            steps = np.linalg.norm(np.diff(np.vstack([cur_foot] + feet), axis=0), axis=1)
            if steps.max() <= max_step:
                break
            n *= 2
        out.extend(path)
        cur, cur_foot = path[-1], feet[-1]
    return [dict(zip(lh.JOINTS, map(float, p))) for p in out[:count]]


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
    node = node_factory(params_file)
    harness.handshake()
    oracle = lh.Oracle(urdf_of(params_file))
    cmds = random_walk(oracle, np.random.default_rng(4), COUNT)
    worst_p = worst_r = 0.0
    for i, values in enumerate(cmds):
        stamp = 1_000_000_000 * (1000 + i) + 123
        msg = harness.command(values, stamp=stamp)
        assert msg is not None, f"command {i} got no foot_target within 3 s: {values}\n{node.logs()}"
        dp, dr = check_target(msg, oracle, values)
        worst_p, worst_r = max(worst_p, dp), max(worst_r, dr)
    print(f"{COUNT} commands: worst |p - pinocchio| {worst_p:.2e} m, |R - pinocchio| {worst_r:.2e}")
    assert node.running()


def test_joint_state_commands_keep_unnamed_joints(harness, node_factory, params_file, urdf_of):
    """/leg/desired_joint_states by canonical name; joints not named keep their last value."""
    node_factory(params_file)
    harness.handshake(inputs=("angles", "joint_states_in"))
    oracle = lh.Oracle(urdf_of(params_file))
    state = dict.fromkeys(lh.JOINTS, 0.0)
    steps = [
        (["knee_flexion"], [0.02]),
        (["hip_flexion", "knee_flexion"], [0.01, 0.04]),
        (["hip_adduction"], [-0.01]),
        (["knee_rotation", "knee_gap", "knee_sliding"], [0.2, 0.001, 0.003]),
        (["knee_flexion"], [0.06]),
    ]
    for i, (names, positions) in enumerate(steps):
        state.update(zip(names, positions))
        stamp = 2_000_000_000_000 + i
        msg = harness.command(stamp=stamp, joint_state=(names, positions))
        assert msg is not None, f"joint state {i} ({names}) got no foot_target"
        check_target(msg, oracle, state)
    # A LegJointAngles command sets every joint; a later JointState starts from it.
    full = dict(state, hip_flexion=0.015, knee_flexion=0.05)
    check_target(harness.command(full, stamp=2_000_000_000_100), oracle, full)
    state = dict(full, knee_varus=0.01)
    msg = harness.command(stamp=2_000_000_000_101, joint_state=(["knee_varus"], [0.01]))
    check_target(msg, oracle, state)


def test_zero_stamp_is_replaced_by_now(harness, node_factory, params_file):
    node_factory(params_file)
    harness.handshake()
    start = len(harness.col["foot_target"])
    harness.send_angles({"knee_flexion": 0.01})
    msg = harness.col["foot_target"].wait_for(lambda m: True, 3.0, start=start)
    assert msg is not None
    now = harness.node.get_clock().now().nanoseconds
    assert abs(now - lh.stamp_ns(msg.header.stamp)) < 5e9, "stamp is not 'now'"
