"""The clinical workflow over real DDS: `leg_dh calibrate` on a recorded sweep writes the
patient file, and the node started with `--ros-args --params-file PATIENT.yaml` serves and
uses it as it is.

`leg_dh simulate --patient unseen --duration 40` writes a session of a patient the defaults
do not describe (knee sliding up to 27 mm, medial and gap offsets, a CT hip center 5.4 mm
off; four 10 s knee sweeps) and its CT file. `calibrate --to 20` fits the first half (no
DDS). The node runs with the calibrated file and bag_player.py plays the bag into it at
twice the recorded pace (the node pairs and measures by header stamp, so the pace does not
change what it computes).

Checked:
- GetParameters of every parameter in the file equals the file's value, read here with
  PyYAML; the calibrated ones (hip center, the four knot lists) differ from the CT file's;
- model_error's coupled foot error stays under 1.5 mm at every sample of the second half
  (the criterion tests/calibrate_session.rs holds `replay` to), where `replay` with the CT
  file and its default curve gives more than 5 mm there; at every sample it is the coupled
  error `replay --config PATIENT.yaml` computes for the same stamp.
"""

import re

import pytest
import yaml

import legdh_harness as lh

DURATION = 40  # s: four knee sweeps
HALF = DURATION / 2
RATE = 120
SPEED = 2.0
CRITERION = 1.5e-3  # m: the coupled foot error the calibrated file must keep at every sample
DEFAULT_AT_LEAST = 5e-3  # m: what the CT file's default curve must exceed (several mm)
CALIBRATED = ("calibration.pelvis.hip_center", "coupling.flexion_knots", "coupling.sliding_knots",
              "coupling.medial_knots", "coupling.gap_knots")


class Yaml12Loader(yaml.SafeLoader):
    """PyYAML is YAML 1.1, where `1e-5` (no dot, no exponent sign) is a string; the ROS 2
    params parser, like YAML 1.2, reads it as a double."""


Yaml12Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][-+]?[0-9]+)?$"),
    list("-+0123456789."))


def file_params(path):
    """{dotted name: value} of the node's section of a ROS 2 parameter file."""
    with open(path) as f:
        tree = yaml.load(f, Loader=Yaml12Loader)[lh.NODE_NAME]["ros__parameters"]
    out = {}

    def walk(prefix, v):
        if isinstance(v, dict):
            for k, w in v.items():
                walk(f"{prefix}{k}.", w)
        else:
            out[prefix[:-1]] = v
    walk("", tree)
    return out


def same(a, b):
    """A file value against a parameter value: lists element-wise, numbers exactly (a whole
    number in the file may be a double parameter)."""
    if isinstance(a, (list, tuple)) or isinstance(b, (list, tuple)) or hasattr(b, "tolist"):
        a, b = list(a), list(b)
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return float(a) == float(b)
    return a == b


def second_half_max(bag, config, out):
    """The max coupled foot error of `replay --config` over the second half of the bag."""
    rows = lh.replay_rows(bag, config, out)
    t0 = float(rows[0]["t"])
    return max(float(r["foot_error_coupled_norm"]) for r in rows if float(r["t"]) - t0 >= HALF)


def replay_by_stamp(bag, config, out):
    rows = lh.replay_rows(bag, config, out)
    out = {}
    for r in rows:  # stamp: "SEC.NANOSEC", nine digits
        sec, nsec = r["stamp"].split(".")
        out[int(sec) * 1_000_000_000 + int(nsec)] = float(r["foot_error_coupled_norm"])
    return out


@pytest.fixture(scope="module")
def patient(tmp_path_factory, node_bin):
    d = tmp_path_factory.mktemp("patient")
    bag, ct, pat, printed = lh.unseen_patient(d, DURATION, to=HALF)
    print(printed)
    return {"bag": bag, "ct": ct, "file": pat, "dir": d,
            "default_second_half": second_half_max(bag, ct, d / "replay_ct")}


def test_the_node_serves_and_uses_the_calibrated_patient_file(harness, node_factory, patient):
    # Every sample must be measured: a player that stalls past the 50 ms default on a busy
    # machine would make some stale, so the timeout is widened as in test_bag_replay.py.
    node = node_factory(patient["file"], extra_args=("-p", "tracking_timeout:=1.0"))
    harness.handshake(inputs=("pelvis", "femur", "tibia"), outputs=("model_error",))

    # (a) the parameters are the file's
    want = file_params(patient["file"])
    ct = file_params(patient["ct"])
    unchanged = [n for n in CALIBRATED if same(want[n], ct[n])]
    assert not unchanged, f"calibrate left {unchanged} at the CT file's values"
    names = sorted(n for n in want if n not in ("use_sim_time", "tracking_timeout"))
    got = dict(zip(names, lh.get_params(lh.param_client(harness), names)))
    differ = {n: (want[n], got[n]) for n in names if not same(want[n], got[n])}
    assert not differ, f"GetParameters differs from {patient['file'].name}: {differ}"

    # (b) the second half, live
    errors = harness.col["model_error"]
    summary = lh.play_bag(harness, patient["bag"], 0.5, DURATION / SPEED + 60, speed=SPEED)
    print(f"player: {summary}")
    total = DURATION * RATE
    errors.wait_count(total, 5.0)
    msgs = errors.msgs()
    assert len(msgs) == total, f"{len(msgs)} model_error of {total}\n{node.logs()}"
    t0 = min(lh.stamp_ns(m.header.stamp) for m in msgs)
    second = [(lh.stamp_ns(m.header.stamp) - t0, m.foot_error_coupled_norm) for m in msgs
              if lh.stamp_ns(m.header.stamp) - t0 >= HALF * 1e9]
    assert len(second) == total // 2, len(second)
    worst_t, worst = max(second, key=lambda s: s[1])
    offline = replay_by_stamp(patient["bag"], patient["file"], patient["dir"] / "replay_patient")
    missing = [m for m in msgs if lh.stamp_ns(m.header.stamp) not in offline]
    assert not missing, f"{len(missing)} live stamps not in the replay, first {missing[0].header.stamp}"
    diff = max(abs(m.foot_error_coupled_norm - offline[lh.stamp_ns(m.header.stamp)]) for m in msgs)
    print(f"live vs replay --config PATIENT.yaml, per stamp: max |diff| {diff:.3e} m")
    default = patient["default_second_half"]
    print(f"coupled foot error over the second half, max (mm): live with the patient file "
          f"{1e3 * worst:.3f} (at {worst_t / 1e9:.3f} s); replay with the CT file {1e3 * default:.3f}")
    assert default > DEFAULT_AT_LEAST, f"the CT file's default curve gives only {1e3 * default:.3f} mm"
    # One measurement pipeline (src/measure) in both: the same numbers, to rounding.
    assert diff <= 1e-12, f"live coupled error differs from replay with the patient file by {diff:.3e} m"
    assert worst < CRITERION, (f"live coupled foot error {1e3 * worst:.3f} mm at {worst_t / 1e9:.3f} s "
                               f"with {patient['file'].name} (criterion {1e3 * CRITERION:.1f} mm)")
