"""Live learning (`coupling.learn`): the node learns the unseen patient's knee from tracking
over real DDS and ends up where the offline calibration does.

`leg_dh simulate --patient unseen --duration 40` writes a session of a patient the defaults
do not describe (knee sliding up to 27 mm, medial and gap offsets, a CT hip centre 5.4 mm
off): four knee sweeps of 10 s (-5° ... 120° ... -5°). Offline, `leg_dh calibrate` over the
whole bag gives the calibrated file and `leg_dh replay` with it the calibrated coupled foot
error (max over the second half); `replay` with the session's CT file gives the default
curve's error. Live, the node runs with the CT file and `coupling.learn:=true`, and
bag_player.py plays the bag at the recorded pace.

Checked:
- leg/knee_calibration (reliable, transient local) arrives with samples > 0; from the end of
  the first sweep on it has a knot grid and an empty `status`;
- model_error's coupled foot error over the last sweep is at most the offline calibrated
  figure + TOLERANCE (see there), far below the default curve's;
- ~/apply_calibration then succeeds, and GetParameters returns the last knee_calibration's
  knots and hip centre (which is within 1 mm of the offline file's);
- before any motion the service refuses, naming what is missing.
"""

import csv
import math
import subprocess
import time

import pytest
import yaml

import legdh_harness as lh

DURATION = 40  # s: four knee sweeps
SWEEP = 10.0  # s: the simulator's knee flexion cycle (sim::motion::KNEE_PERIOD)
RATE = 120
# The live coupled error over the last sweep may exceed the offline calibrated figure by
# this much (m). The live fit is the same estimator as `calibrate`'s but on the node's own
# knot grid (over the configured flexion limits) and refreshed once a second; marker noise
# alone moves single-sample errors by a few tenths of a millimetre. 0.5 mm is a third of the
# 1.5 mm the calibration must reach and a thirtieth of the default curve's error here
# (~15 mm on the first sweep).
TOLERANCE = 0.5e-3
HIP_TOLERANCE = 1e-3  # m: learned hip centre against the offline calibrated file's
APPLIED = ("coupling.flexion_knots", "coupling.sliding_knots", "coupling.medial_knots",
           "coupling.gap_knots", "calibration.pelvis.hip_center")
SERVICE = "/leg_dh/apply_calibration"


def replay_errors(bag, config, out):
    subprocess.run([lh.leg_dh_bin(), "replay", str(bag), "--config", str(config), "--out", str(out),
                    "--no-plots"], check=True, capture_output=True, text=True, timeout=120)
    with open(out / "errors.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    t0 = float(rows[0]["t"])
    return [(float(r["t"]) - t0, float(r["foot_error_coupled_norm"])) for r in rows]


def params_of(path):
    with open(path) as f:
        return yaml.safe_load(f)["leg_dh"]["ros__parameters"]


@pytest.fixture(scope="module")
def session(tmp_path_factory, node_bin):
    d = tmp_path_factory.mktemp("learning")
    bag, ct, cal = d / "U.mcap", d / "U.yaml", d / "U_calibrated.yaml"
    subprocess.run([node_bin, "simulate", "--patient", "unseen", "--duration", str(DURATION), "--out", str(bag)],
                   check=True, capture_output=True, timeout=120)
    r = subprocess.run([node_bin, "calibrate", str(bag), "--config", str(ct), "-o", str(cal)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, f"calibrate failed:\n{r.stdout}\n{r.stderr}"
    calibrated = replay_errors(bag, cal, d / "replay_calibrated")
    default = replay_errors(bag, ct, d / "replay_ct")
    assert len(calibrated) == DURATION * RATE
    return {
        "bag": bag, "ct": ct, "calibrated_file": cal,
        "offline": max(e for t, e in calibrated if t >= DURATION / 2),
        "default_first_sweep": max(e for t, e in default if t < SWEEP),
        "hip_center": params_of(cal)["calibration"]["pelvis"]["hip_center"],
    }


def calibration_collector(harness):
    from leg_msgs.msg import KneeCalibration

    col = lh.Collector()
    sub = harness.node.create_subscription(KneeCalibration, "/leg/knee_calibration", col,
                                           lh.qos(10, transient_local=True))
    return col, sub


def apply_client(harness):
    from std_srvs.srv import Trigger

    client = harness.node.create_client(Trigger, SERVICE)
    assert client.wait_for_service(timeout_sec=10.0), f"{SERVICE} not found"
    return client


def apply(client):
    from std_srvs.srv import Trigger

    return lh.call(client.call_async(Trigger.Request()), timeout=10.0)


def test_apply_is_refused_before_any_motion(harness, node_factory):
    node = node_factory(extra_args=("-p", "coupling.learn:=true"))
    col, sub = calibration_collector(harness)
    assert lh.wait_until(lambda: sub.get_publisher_count() > 0, 10.0), "no knee_calibration publisher"
    first = col.wait_for(lambda m: True, 5.0)
    assert first is not None, f"no knee_calibration (transient local) after matching\n{node.logs()}"
    assert first.samples == 0 and not first.hip_center_valid and first.status, first
    r = apply(apply_client(harness))
    print(f"refused: {r.message!r}; knee_calibration status {first.status!r}")
    assert not r.success, r.message
    # The reason names what is missing: the hip centre's SCoRE and its samples.
    assert "hip centre" in r.message and "SCoRE" in r.message and "samples" in r.message, r.message

    # With learning off the service says so.
    client = apply_client(harness)
    node.stop()
    assert lh.wait_until(lambda: not client.service_is_ready(), 10.0), "stopped node's service still seen"
    node_factory(extra_args=("-p", "coupling.learn:=false"), name="nolearn")
    assert client.wait_for_service(timeout_sec=10.0), f"{SERVICE} of the second node not found"
    r = apply(client)
    assert not r.success and "coupling.learn" in r.message, r.message


def test_live_learning_reaches_the_offline_calibration(harness, node_factory, session):
    node = node_factory(session["ct"], extra_args=("-p", "coupling.learn:=true", "-p", "tracking_timeout:=1.0"))
    col, sub = calibration_collector(harness)
    harness.handshake(inputs=("pelvis", "femur", "tibia"), outputs=("model_error",))
    assert lh.wait_until(lambda: sub.get_publisher_count() > 0, 10.0), "no knee_calibration publisher"
    client = apply_client(harness)
    # Right at the start, before any sample, applying is refused with the reason.
    early = apply(client)
    assert not early.success and "hip centre" in early.message, early.message

    errors = harness.col["model_error"]
    summary = lh.play_bag(harness, session["bag"], 0.5, DURATION + 60)
    print(f"player: {summary}")
    total = DURATION * RATE
    errors.wait_count(total, 5.0)
    # The estimate of every sample: once a second, so within ~2 s of the last pose.
    last = col.wait_for(lambda m: m.samples >= total, 5.0)
    assert last is not None, (f"no knee_calibration with {total} samples; last "
                              f"{[m.samples for m in col.msgs()][-3:]}\n{node.logs()}")
    time.sleep(1.2)  # one more tick: nothing changes without samples
    cals = col.msgs()
    last = cals[-1]
    assert last.samples == total, last.samples

    # (i) the calibration messages
    assert cals and any(m.samples > 0 for m in cals)
    after_first = [m for m in cals if m.samples >= SWEEP * RATE]
    assert after_first, [m.samples for m in cals]
    for m in after_first:
        assert len(m.flexion_knots) >= 2 and len(m.sliding_knots) == len(m.flexion_knots)
        assert len(m.medial_knots) == len(m.gap_knots) == len(m.knot_samples) == len(m.flexion_knots)
        assert m.status == "", f"{m.samples} samples: status {m.status!r}"
        assert m.hip_center_valid
    diag = harness.col["diagnostics"].msgs()
    cal_status = [s for a in diag if (s := lh.find_status(a, "calibration")) is not None]
    assert cal_status and cal_status[-1]["values"].get("applicable") == "true", cal_status[-1:]

    # (ii) the live coupled error, by header stamp (the bag's), per sweep
    msgs = errors.msgs()
    t0 = min(lh.stamp_ns(m.header.stamp) for m in msgs)
    by_sweep = {}
    for m in msgs:
        k = int((lh.stamp_ns(m.header.stamp) - t0) / 1e9 // SWEEP)
        by_sweep.setdefault(k, []).append(m.foot_error_coupled_norm)
    live = {k: max(v) for k, v in sorted(by_sweep.items())}
    offline, default = session["offline"], session["default_first_sweep"]
    print("coupled foot error, max per sweep (mm): live "
          + ", ".join(f"{k}: {1e3 * v:.3f}" for k, v in live.items())
          + f"; offline calibrated (2nd half) {1e3 * offline:.3f}; default curve, first sweep "
          f"{1e3 * default:.3f} offline, {1e3 * live[0]:.3f} live")
    assert len(msgs) == total, len(msgs)
    assert offline + TOLERANCE < default / 3, (offline, default)
    last_sweep = live[max(live)]

    # (iii) apply: the parameters become the last estimate (the errors above were all
    # collected before it; their verdict comes last so that both are always checked)
    r = apply(client)
    assert r.success, r.message
    print(f"apply_calibration: {r.message}")
    got = dict(zip(APPLIED, lh.get_params(lh.param_client(harness), APPLIED)))
    want = {
        "coupling.flexion_knots": list(last.flexion_knots),
        "coupling.sliding_knots": list(last.sliding_knots),
        "coupling.medial_knots": list(last.medial_knots),
        "coupling.gap_knots": list(last.gap_knots),
        "calibration.pelvis.hip_center": [last.hip_center.x, last.hip_center.y, last.hip_center.z],
    }
    for name in APPLIED:
        assert len(got[name]) == len(want[name]), (name, got[name], want[name])
        worst = max(abs(a - b) for a, b in zip(got[name], want[name]))
        assert worst <= 1e-12, f"{name}: parameter {got[name]} vs knee_calibration {want[name]}"
    hip_shift = math.dist(got["calibration.pelvis.hip_center"], session["hip_center"])
    print(f"learned hip centre vs offline file: {1e3 * hip_shift:.4f} mm")
    assert hip_shift <= HIP_TOLERANCE

    # (ii) the verdict
    assert last_sweep <= offline + TOLERANCE, (
        f"live coupled error over the last sweep {1e3 * last_sweep:.3f} mm > offline calibrated "
        f"{1e3 * offline:.3f} mm + {1e3 * TOLERANCE:.1f} mm")
