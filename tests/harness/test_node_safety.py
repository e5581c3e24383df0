"""Every safety rule: no foot target, a WARN on /diagnostics naming the field, the rejection counted.

After each bad message the node must still answer a good one (it neither died nor latched),
and the good one is judged against the last accepted target (the straight leg here).
Commands meant to pass only one limit's test are paced so that the speed limits
(max_foot_speed 0.5 m/s, max_foot_angular_speed 2 rad/s, over arrival time) do not refuse
them first; test_node_motion_limits.py tests those.
"""

import math

import numpy as np
import pytest

import legdh_harness as lh

QUIET = 0.4  # s: how long "no foot target" is watched for after a bad command
FEMUR, TIBIA = 0.453, 0.372

# (id, how to send, field the rejection must name, other words it must contain (any of))
BAD = [
    ("nan", {"angles": {"knee_flexion": math.nan}}, "knee_flexion", ("nan", "finite")),
    ("inf", {"angles": {"hip_flexion": math.inf}}, "hip_flexion", ("inf", "finite")),
    ("-inf", {"angles": {"knee_gap": -math.inf}}, "knee_gap", ("inf", "finite")),
    ("above_upper", {"angles": {"knee_flexion": 2.5}}, "knee_flexion", ("2.44", "limit", "range")),
    ("below_lower", {"angles": {"knee_gap": -0.0001}}, "knee_gap", ("limit", "range", "0")),
    ("joint_state_unknown_name", {"js": (["knee_flexion", "ankle_dorsiflexion"], [0.01, 0.0])},
     "ankle_dorsiflexion", ("unknown",)),
    ("joint_state_length_mismatch", {"js": (["knee_flexion", "hip_flexion"], [0.01])},
     "position", ("name", "length", "2", "1")),
    ("joint_state_nan", {"js": (["knee_varus"], [math.nan])}, "knee_varus", ("nan", "finite")),
    ("locked_joint_moved", {"angles": {"hip_rotation": 0.1}, "procedure": "knee_arthroscopy"},
     "hip_rotation", ("knee_arthroscopy", "locked")),
    ("locked_joint_sliding", {"angles": {"knee_sliding": 0.001}, "procedure": "knee_arthroscopy"},
     "knee_sliding", ("knee_arthroscopy", "locked")),
    ("unknown_procedure", {"angles": {"knee_flexion": 0.01}, "procedure": "hip_replacement_xyz"},
     "procedure", ("hip_replacement_xyz",)),
    # 0.04 rad of hip flexion: 33 mm, but only 0.04 rad of rotation (max_foot_rotation_step
    # 0.1) and, 0.2 s after the baseline, 0.17 m/s (max_foot_speed 0.5): only the step is too big.
    ("step_too_big", {"angles": {"hip_flexion": 0.04}}, "max_foot_step", ("0.02", "step", "20")),
]


def send_bad(harness, spec, stamp):
    if "js" in spec:
        harness.send_joint_state(*spec["js"], stamp=stamp)
    else:
        harness.send_angles(spec["angles"], stamp=stamp, procedure=spec.get("procedure", ""))


def counters(s):
    return int(s["values"]["accepted"]), int(s["values"]["rejected"])


@pytest.fixture
def node(harness, node_factory, params_file):
    n = node_factory(params_file)
    harness.handshake(inputs=("angles", "joint_states_in"), outputs=("foot_target", "diagnostics"))
    return n


def baseline_status(harness):
    """The commands status after a first accepted command (its counters as the baseline)."""
    start = len(harness.col["diagnostics"])
    assert harness.command({"knee_flexion": 0.001}, stamp=5_000_000_001) is not None
    s = lh.commands_status(harness, start, lambda s: int(s["values"].get("accepted", "0")) >= 1, 3.0)
    assert s is not None, "no /diagnostics commands status within 3 s (1 Hz expected)"
    for key in ("accepted", "rejected", "last_rejection"):
        assert key in s["values"], f"commands status has no '{key}': {s}"
    return s


@pytest.mark.parametrize("case", BAD, ids=[b[0] for b in BAD])
def test_bad_command_is_refused_and_diagnosed(harness, node, case, urdf_of, params_file):
    _, spec, field, words = case
    base = baseline_status(harness)
    acc0, rej0 = counters(base)
    lh.time.sleep(0.2)  # after the baseline target: no speed limit comes into it
    ft_start = len(harness.col["foot_target"])
    d_start = len(harness.col["diagnostics"])
    t_sent = lh.time.monotonic()
    send_bad(harness, spec, stamp=6_000_000_007)
    # The rejection is published at once (not only at the 1 Hz tick).
    s = lh.commands_status(harness, d_start, lambda s: int(s["values"]["rejected"]) > rej0, 1.5)
    t_diag = lh.time.monotonic() - t_sent
    assert s is not None, f"no /diagnostics with rejected > {rej0} within 1.5 s"
    assert s["level"] == lh.WARN, f"level {s['level']} (want WARN=1): {s}"
    acc, rej = counters(s)
    assert rej == rej0 + 1 and acc == acc0, s
    reason = s["values"]["last_rejection"]
    assert field in reason, f"last_rejection does not name '{field}': {reason!r}"
    assert any(w.lower() in reason.lower() for w in words), f"{reason!r} lacks any of {words}"
    lh.time.sleep(max(0.0, QUIET - t_diag))
    assert len(harness.col["foot_target"]) == ft_start, "a refused command produced a foot target"
    # Still alive and unlatched: a good command is answered and counted.
    good = {"knee_flexion": 0.002}
    d_start = len(harness.col["diagnostics"])
    msg = harness.command(good, stamp=7_000_000_000)
    assert msg is not None, "the node did not answer a good command after the bad one"
    oracle = lh.Oracle(urdf_of(params_file))
    p_ref, _ = oracle.foot(good)
    assert np.max(np.abs(lh.pose_arrays(msg)[0] - p_ref)) < 1e-9
    s = lh.commands_status(harness, d_start, lambda s: counters(s)[0] > acc0, 2.5)
    assert s is not None and counters(s) == (acc0 + 1, rej0 + 1), s


def test_per_field_checks_run_before_the_step_limit(harness, node):
    """A message that is both out of range and a huge step names the field, not the step."""
    base = baseline_status(harness)
    _, rej0 = counters(base)
    d_start = len(harness.col["diagnostics"])
    harness.send_angles({"hip_flexion": 1.5, "knee_flexion": 3.0}, stamp=8_000_000_000)
    s = lh.commands_status(harness, d_start, lambda s: counters(s)[1] > rej0, 1.5)
    assert s is not None
    assert "knee_flexion" in s["values"]["last_rejection"], s
    assert "max_foot_step" not in s["values"]["last_rejection"], s


def chord(theta, radius=FEMUR + TIBIA):
    return 2 * radius * math.sin(theta / 2)


def test_step_limit_boundary_and_reference(harness, node):
    """19.5 mm from the last accepted target passes, 20.5 mm does not, and the reference
    moves only with accepted targets (a refused one does not become the new reference)."""
    r = FEMUR + TIBIA
    th_ok = 2 * math.asin(0.0195 / (2 * r))
    th_bad = 2 * math.asin(0.0205 / (2 * r))
    assert chord(th_ok) < 0.02 < chord(th_bad)
    assert harness.command({"hip_flexion": th_ok}, stamp=9_000_000_001) is not None
    # From th_ok, 0.0205 m further is refused; the reference stays at th_ok.
    th_next_bad = th_ok + th_bad
    # 0.1 s apart: at most 0.2 m/s, so only the step limit decides.
    assert harness.command({"hip_flexion": th_next_bad}, stamp=9_000_000_002, timeout=QUIET, pace=0.1) is None
    assert harness.command({"hip_flexion": th_ok + th_ok}, stamp=9_000_000_003, pace=0.1) is not None


def test_rejections_reach_rosout(harness, node):
    """The WARN also goes to /rosout, naming the field."""
    from rcl_interfaces.msg import Log

    col = lh.Collector()
    harness.node.create_subscription(Log, "/rosout", col, lh.qos(100))
    assert lh.wait_until(lambda: harness.node.count_publishers("/rosout") > 0, 10)
    lh.time.sleep(0.3)
    harness.send_angles({"knee_varus": 1.0}, stamp=9_500_000_000)
    msg = col.wait_for(lambda m: "knee_varus" in m.msg, 3.0)
    assert msg is not None, [m.msg for m in col.msgs()]
    assert msg.level == 30, f"level {msg.level} (WARN = 30)"
