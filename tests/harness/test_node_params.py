"""Parameters through rclpy's parameter client (the services `ros2 param` uses)."""

import numpy as np
import pytest

import legdh_harness as lh

EXPECTED = [
    "patient.femur_length", "patient.tibia_length", "patient.side", "procedure",
    "joint_limits.knee_flexion.upper", "joint_limits.knee_flexion.lower",
    "joint_limits.body_align.lower", "tracking.pairing_tolerance",
    "max_foot_step", "tracking_timeout", "coupling.apply_to_commands",
    "max_foot_rotation_step", "max_foot_speed", "max_foot_angular_speed", "diagnostics_period",
    "foot_target_frame", "frame_prefix", "publish_tf", "topics.foot_target", "topics.tf",
]


def get(client, names):
    from rclpy.parameter import parameter_value_to_python

    r = lh.call(client.get_parameters(names))
    return [parameter_value_to_python(v) for v in r.values]


def test_list_and_get(client):
    r = lh.call(client.list_parameters([], 0))
    names = set(r.result.names)
    missing = [n for n in EXPECTED if n not in names]
    assert not missing, f"not listed: {missing}; listed: {sorted(names)}"
    vals = get(client, ["patient.femur_length", "joint_limits.knee_flexion.upper", "max_foot_step",
                        "tracking_timeout", "coupling.apply_to_commands", "procedure"])
    assert vals[0] == pytest.approx(0.453, abs=0)
    assert vals[1] == pytest.approx(2.443460952792061, abs=1e-15)
    assert vals[2] == pytest.approx(0.020, abs=1e-15)
    assert vals[3] == pytest.approx(0.050, abs=1e-15)
    assert vals[4] is False
    assert vals[5] == "full"


def test_valid_set_takes_effect_and_republishes_description(harness, client, tmp_path, urdf_of):
    from rclpy.parameter import Parameter

    rd = harness.col["robot_description"]
    assert rd.wait_for(lambda m: True, 5.0) is not None
    n_rd = len(rd)
    r = lh.call(client.set_parameters([Parameter("patient.femur_length", value=0.46)]))
    assert r.results[0].successful, r.results[0].reason
    assert get(client, ["patient.femur_length"]) == [0.46]
    # /robot_description republished with the new femur length (Pinocchio reads it).
    assert rd.wait_count(n_rd + 1, 5.0) > n_rd, "/robot_description not republished"
    xml = rd.msgs()[-1].data
    p, _ = lh.Oracle(xml=xml).foot({})
    assert abs(p[2] + (0.46 + 0.372)) < 1e-12, p
    want = urdf_of(lh.write_params(tmp_path / "l46.yaml", "    patient: {femur_length: 0.46}\n")).read_text()
    assert xml.strip() == want.strip(), "republished URDF differs from `leg_dh urdf` with femur 0.46"
    # The next foot target uses it (7 mm from the straight 0.453 leg: within the step limit).
    oracle = lh.Oracle(xml=want)
    values = {"knee_flexion": 0.01}
    msg = harness.command(values, stamp=20_000_000_000)
    assert msg is not None
    p_ref, r_ref = oracle.foot(values)
    p, rot = lh.pose_arrays(msg)
    assert np.max(np.abs(p - p_ref)) < 1e-9 and np.max(np.abs(rot - r_ref)) < 1e-9


def test_max_foot_step_parameter_is_live(harness, client):
    from rclpy.parameter import Parameter

    # 0.06 rad hip flexion moves the foot 2 * 0.825 * sin(0.03) = 49.5 mm (and turns it
    # 0.06 rad, under max_foot_rotation_step): refused at 20 mm, accepted at 0.06 m (the
    # range ends at 0.1 m). 0.5 s after the last command: 0.1 m/s, under max_foot_speed.
    assert harness.command({}, stamp=20_999_999_999) is not None  # the straight leg: the reference
    assert harness.command({"hip_flexion": 0.06}, stamp=21_000_000_000, timeout=0.5, pace=0.5) is None
    r = lh.call(client.set_parameters([Parameter("max_foot_step", value=0.06)]))
    assert r.results[0].successful, r.results[0].reason
    assert harness.command({"hip_flexion": 0.06}, stamp=21_000_000_001, pace=0.5) is not None


@pytest.mark.parametrize("name,value,words", [
    ("patient.femur_length", -1.0, ("femur_length",)),
    ("patient.tibia_length", 0.0, ("tibia_length",)),
    ("joint_limits.knee_flexion.upper", -1.0, ("knee_flexion",)),   # excludes the straight leg / inverted
    ("patient.side", "middle", ("side",)),
    ("procedure", "no_such_procedure", ("procedure",)),
    ("max_foot_step", -0.01, ("max_foot_step",)),
    ("max_foot_step", 0.2, ("max_foot_step",)),   # above the range's 0.1 m
    ("tracking_timeout", 0.0, ("tracking_timeout",)),
    ("max_foot_rotation_step", 0.0, ("max_foot_rotation_step",)),
    ("max_foot_speed", 5.0, ("max_foot_speed",)),
])
def test_invalid_set_is_refused_with_a_reason_and_changes_nothing(harness, client, name, value, words):
    from rclpy.parameter import Parameter

    before = get(client, [name])
    rd_n = len(harness.col["robot_description"])
    r = lh.call(client.set_parameters([Parameter(name, value=value)]))
    res = r.results[0]
    assert not res.successful, f"{name} = {value!r} was accepted"
    assert res.reason and any(w in res.reason for w in words), f"reason {res.reason!r}"
    assert get(client, [name]) == before
    # Nothing changed: the straight-leg neighbour is still answered with the old model.
    msg = harness.command({"knee_flexion": 0.01}, stamp=22_000_000_000)
    assert msg is not None
    p, _ = lh.pose_arrays(msg)
    assert abs(np.linalg.norm(p) - 0.825) < 1e-4
    lh.time.sleep(0.2)
    assert len(harness.col["robot_description"]) == rd_n, "a refused set republished /robot_description"


def test_atomic_set_valid_only_as_a_whole_is_accepted_whole(client):
    """A fourth coupling knot needs the four knot arrays at once: alone, the flexion knots
    are refused (the other arrays keep three values); in one SetParametersAtomically
    request all four take effect."""
    from rclpy.parameter import Parameter

    names = ["coupling.flexion_knots", "coupling.sliding_knots", "coupling.medial_knots",
             "coupling.gap_knots"]
    values = [[0.0, 1.0, 1.5, 2.0], [0.0, 0.01, 0.014, 0.02], [0.0, 0.0005, 0.001, 0.001],
              [0.0, 0.0, 0.0005, 0.001]]
    before = get(client, names)
    alone = lh.call(client.set_parameters([Parameter(names[0], value=values[0])])).results[0]
    assert not alone.successful and "one value per coupling.flexion_knots" in alone.reason, alone.reason
    assert [list(v) for v in get(client, names)] == [list(v) for v in before]
    r = lh.call(client.set_parameters_atomically([Parameter(n, value=v) for n, v in zip(names, values)]))
    assert r.result.successful, r.result.reason
    assert [list(v) for v in get(client, names)] == values


def test_atomic_set_with_a_bad_member_changes_nothing(harness, client):
    """One invalid member refuses the whole request: the valid member is not applied
    either (the step limit stays 20 mm: a 15 mm step is still accepted)."""
    from rclpy.parameter import Parameter

    before = get(client, ["max_foot_step", "joint_limits.knee_flexion.upper"])
    r = lh.call(client.set_parameters_atomically([Parameter("max_foot_step", value=0.005),
                                                 Parameter("joint_limits.knee_flexion.upper", value=-1.0)]))
    assert not r.result.successful
    assert "knee_flexion" in r.result.reason, r.result.reason
    assert get(client, ["max_foot_step", "joint_limits.knee_flexion.upper"]) == before
    # Straight leg -> hip flexion 0.018 rad moves the foot 0.825 m * 0.018 = 14.9 mm.
    msg = harness.command({"hip_flexion": 0.018}, stamp=23_000_000_000)
    assert msg is not None, "a 15 mm step was refused: max_foot_step changed"


@pytest.mark.parametrize("name, value, says", [
    ("max_foot_step", ["a"] * 20_000, "a string array of 20000 elements"),
    ("procedure", "x" * (1 << 20), "a string of 1048576 bytes"),
], ids=["array_20000", "string_1MiB"])
def test_a_huge_refused_value_is_answered_briefly_and_the_next_set_too(harness, client, name, value, says):
    """A refused 20,000-element array or 1 MB string is named by its type and size, not
    repeated: the refusal comes within 1 s, under 1 KiB; the next set from the same client
    is answered; the log says it briefly too."""
    from rclpy.parameter import Parameter

    t0 = lh.time.monotonic()
    future = client.set_parameters([Parameter(name, value=value)])
    assert lh.wait_until(future.done, 1.0), "no answer within 1 s"
    res = future.result().results[0]
    took = lh.time.monotonic() - t0
    assert not res.successful and says in res.reason, res.reason[:300]
    assert len(res.reason.encode()) < 1024, len(res.reason.encode())
    r = lh.call(client.set_parameters([Parameter("max_foot_step", value=0.019)]), timeout=2.0)
    assert r.results[0].successful, r.results[0].reason
    assert get(client, ["max_foot_step"]) == [0.019]
    lh.time.sleep(0.2)
    longest = max(len(ln) for ln in client.node_proc.stderr_text().splitlines())
    assert longest < 2048, f"a log line of {longest} characters"
    print(f"{name}: answered in {took * 1e3:.0f} ms: {res.reason}")
