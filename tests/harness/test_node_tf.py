"""TF, as robot_state_publisher would: /tf gets `<tracking frame> -> pelvis` from each
fresh pelvis pose and the calibration, and the measured leg's moving URDF joints; /tf_static
(transient local) the fixed joints.

The tracker is synthetic (legdh_harness.SyntheticTracker): poses that agree exactly with
Pinocchio's model at chosen joint values, under a pelvis calibration that is not the
identity. Composing `world -> pelvis` and the chain down to `foot` must give the tracked
foot (the tibia body's pose applied to calibration.tibia.ankle_center) within 1e-9 m, and
every link where Pinocchio puts it, carried into `world` by the pelvis pose.
"""

import math

import numpy as np
import pytest

import legdh_harness as lh

rot = lh.axis_rotation

TOL = 1e-9
LINKS = ["body_align_link", "hip_flexion_link", "hip_adduction_link", "femur", "knee", "knee_flexion_link",
         "knee_sliding_link", "knee_varus_link", "knee_medial_link", "knee_gap_link", "tibia_top", "tibia", "foot"]
FIXED = {"knee": "femur", "tibia_top": "knee_gap_link", "foot": "tibia"}  # the URDF's fixed joints: child -> parent
VALUES = {"hip_flexion": 0.4, "hip_adduction": 0.1, "hip_rotation": -0.2, "knee_flexion": 0.7,
          "knee_sliding": 0.005, "knee_varus": 0.03, "knee_medial": 0.001, "knee_gap": 0.001,
          "knee_rotation": 0.2}
HIP_CENTER = (0.01, -0.02, -0.05)
PELVIS = lh.homogeneous(rot([0.3, 0.5, 0.8], 0.7), np.array([0.4, -0.2, 1.2]))  # pelvis body in `world`
MODEL_FRAME = lh.matrix_to_quat(rot([0.0, 0.0, 1.0], 0.3) @ rot([1.0, 0.0, 0.0], 0.1))


def calibrated_params(tmp_path):
    q = ", ".join(repr(float(v)) for v in MODEL_FRAME)
    c = ", ".join(repr(v) for v in HIP_CENTER)
    return lh.write_params(tmp_path / "tf_params.yaml",
                           f"    calibration:\n      pelvis:\n        hip_center: [{c}]\n"
                           f"        model_frame_orientation: [{q}]\n")


def transform_matrix(t):
    tr, q = t.transform.translation, t.transform.rotation
    return lh.homogeneous(lh.quat_to_matrix(q.x, q.y, q.z, q.w), np.array([tr.x, tr.y, tr.z]))


@pytest.fixture
def tf_harness(dds_ok, domain_id):
    lh.tf_message_type()  # fails clearly when tf2_msgs is not built
    h = lh.Harness(domain_id, collect=("foot_target", "model_error", "diagnostics", "tf", "tf_static"))
    try:
        yield h
    finally:
        h.close()


def chain(dynamic, static, frame, root):
    """T_root_frame by composing parent -> child transforms; (matrix, frames walked)."""
    t = np.eye(4)
    walked = [frame]
    while frame != root:
        if frame in dynamic:
            parent, m = dynamic[frame]
        elif frame in static:
            parent, m = static[frame]
        else:
            raise KeyError(f"no transform to {frame!r} (walked {walked})")
        t = m @ t
        frame = parent
        walked.append(frame)
        assert len(walked) < 40, walked
    return t, walked


@pytest.mark.parametrize("prefix", ["", "leg_a/"], ids=["no_prefix", "prefix"])
def test_tf_chain_composes_to_the_tracked_foot(tf_harness, node_factory, tmp_path, urdf_of, prefix):
    h = tf_harness
    params = calibrated_params(tmp_path)
    extra = ("-p", f"frame_prefix:={prefix}") if prefix else ()
    node = node_factory(params, extra_args=extra)
    h.handshake(inputs=("pelvis", "femur", "tibia"), outputs=("model_error", "tf", "tf_static"))
    oracle = lh.Oracle(urdf_of(params))
    st = lh.SyntheticTracker(oracle, PELVIS, hip_center=HIP_CENTER, model_frame_orientation=MODEL_FRAME,
                             frame_id="world")
    ankle = st.tracked_ankle(VALUES)
    assert np.max(np.abs(ankle - st.foot_in_tracker(VALUES)[:3, 3])) < 1e-12  # the tracker agrees with Pinocchio
    with lh.TrackerThread(h, st, VALUES) as tr:
        assert h.col["model_error"].wait_count(10, 5.0) >= 10, f"no model_error\n{node.logs()}"
        lh.time.sleep(0.1)
    lh.time.sleep(0.1)  # the last samples' /tf arrives
    stamps = list(tr.stamps)
    me = h.col["model_error"].msgs()[-1]
    print(f"model_error of the synthetic tracker: foot {me.foot_error_norm:.2e} m, knee {me.knee_error_norm:.2e} m")
    static = {}
    for msg in h.col["tf_static"].msgs():
        for t in msg.transforms:
            static[t.child_frame_id] = (t.header.frame_id, transform_matrix(t))
    want_static = {prefix + c: prefix + p for c, p in FIXED.items()}
    assert {c: p for c, (p, _) in static.items()} == want_static, f"/tf_static: {sorted(static)}"
    by_stamp = {}
    for msg in h.col["tf"].msgs():
        for t in msg.transforms:
            by_stamp.setdefault(lh.stamp_ns(t.header.stamp), []).append(t)
    assert by_stamp, f"nothing on /tf\n{node.logs()}"
    unknown = sorted(set(by_stamp) - set(stamps))
    assert not unknown, f"/tf stamps that are no tracking sample's: {unknown[:5]}"
    checked = 0
    for s in stamps[5:-5]:
        ts = by_stamp.get(s)
        if not ts:
            continue
        dynamic = {}
        for t in ts:
            assert t.child_frame_id not in dynamic, f"{t.child_frame_id} twice at one stamp"
            dynamic[t.child_frame_id] = (t.header.frame_id, transform_matrix(t))
        moving = {prefix + n for n in LINKS if n not in FIXED} | {prefix + "pelvis"}
        assert set(dynamic) == moving, f"/tf children {sorted(dynamic)}, want {sorted(moving)}"
        assert dynamic[prefix + "pelvis"][0] == "world", dynamic[prefix + "pelvis"][0]
        pel = dynamic[prefix + "pelvis"][1]
        assert np.max(np.abs(pel - st.track_from_pelvis)) < TOL, (pel, st.track_from_pelvis)
        foot, walked = chain(dynamic, static, prefix + "foot", "world")
        d = float(np.linalg.norm(foot[:3, 3] - ankle))
        assert d < TOL, f"composed foot {foot[:3, 3]} vs tracked ankle {ankle}: {d:.3e} m (via {walked})"
        for link in LINKS:
            t, _ = chain(dynamic, static, prefix + link, "world")
            want = st.track_from_pelvis @ oracle.transform(link, VALUES)
            dp, dr = np.max(np.abs(t[:3, 3] - want[:3, 3])), np.max(np.abs(t[:3, :3] - want[:3, :3]))
            assert dp < TOL and dr < TOL, f"{link}: |dp| {dp:.2e} m, |dR| {dr:.2e}"
        checked += 1
    assert checked >= 0.8 * len(stamps[5:-5]), f"{checked} of {len(stamps) - 10} samples had a full /tf"
    print(f"{checked} samples: world -> {prefix}pelvis -> ... -> {prefix}foot equals the tracked ankle within {TOL} m")


def test_publish_tf_false_publishes_no_tf(tf_harness, node_factory, tmp_path, urdf_of):
    h = tf_harness
    params = calibrated_params(tmp_path)
    node = node_factory(params, extra_args=("-p", "publish_tf:=false"))
    h.handshake(inputs=("pelvis", "femur", "tibia"), outputs=("model_error",))
    oracle = lh.Oracle(urdf_of(params))
    st = lh.SyntheticTracker(oracle, PELVIS, hip_center=HIP_CENTER, model_frame_orientation=MODEL_FRAME)
    with lh.TrackerThread(h, st, VALUES):
        assert h.col["model_error"].wait_count(30, 5.0) >= 30, f"no model_error\n{node.logs()}"
    lh.time.sleep(0.2)
    assert len(h.col["tf"]) == 0 and len(h.col["tf_static"]) == 0, \
        f"publish_tf false: {len(h.col['tf'])} /tf and {len(h.col['tf_static'])} /tf_static messages"
    assert math.isfinite(h.col["model_error"].msgs()[-1].foot_error_norm)
