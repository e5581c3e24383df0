"""Live learning (`coupling.learn`): the node learns the unseen patient's knee from tracking
over real DDS and ends up where the offline calibration does.

`leg_dh simulate --patient unseen --duration 40` writes a session of a patient the defaults
do not describe (knee sliding up to 27 mm, medial and gap offsets, a CT hip center 5.4 mm
off): four knee sweeps of 10 s (-5° ... 120° ... -5°). Offline, `leg_dh calibrate` over the
whole bag gives the calibrated file and `leg_dh replay` with it the calibrated coupled foot
error (max over the second half); `replay` with the session's CT file gives the default
curve's error. Live, the node runs with the CT file and `coupling.learn:=true`, and
bag_player.py plays the bag at the recorded pace.

Checked:
- leg/knee_calibration (reliable, transient local) arrives with samples > 0; from the end of
  the first sweep on it has a knot grid and an empty `status`;
- model_error's coupled foot error over every sweep after the first is at most the offline
  calibrated figure + TOLERANCE (see there), far below the default curve's;
- ~/apply_calibration then succeeds; GetParameters, a dump as `ros2 param dump` makes it
  (ListParameters, then GetParameters of every listed name) and one /parameter_events
  ParameterEvent all carry the last knee_calibration's knots and hip center (which is within
  1 mm of the offline file's), and the dump's other parameters are unchanged;
- before any motion the service refuses, naming what is missing.
"""

import math
import time

import pytest
import yaml

import legdh_harness as lh

DURATION = 40  # s: four knee sweeps
SWEEP = 10.0  # s: the simulator's knee flexion cycle (sim::motion::KNEE_PERIOD)
RATE = 120
# The live coupled error of each sweep after the first may exceed the offline calibrated
# figure by this much (m). The offline figure is the maximum over 2,400 samples of the
# calibrated model's error, i.e. an extreme of marker noise plus the fit's own error; a
# sweep's maximum is that extreme over 1,200 other samples, with the same estimator fed fewer
# samples on the node's own knot grid and refreshed once a second, so it may differ from it
# by the fit error `calibrate` itself must stay within (0.5 mm on the sliding curve, see
# tests/calibrate_session.rs), a thirtieth of the default curve's error here (~15 mm).
TOLERANCE = 0.5e-3
HIP_TOLERANCE = 1e-3  # m: learned hip center against the offline calibrated file's
APPLIED = ("coupling.flexion_knots", "coupling.sliding_knots", "coupling.medial_knots",
           "coupling.gap_knots", "calibration.pelvis.hip_center")
SERVICE = "/leg_dh/apply_calibration"


def replay_errors(bag, config, out):
    rows = lh.replay_rows(bag, config, out)
    t0 = float(rows[0]["t"])
    return [(float(r["t"]) - t0, float(r["foot_error_coupled_norm"])) for r in rows]


def params_of(path):
    with open(path) as f:
        return yaml.safe_load(f)["leg_dh"]["ros__parameters"]


@pytest.fixture(scope="module")
def session(tmp_path_factory, node_bin):
    d = tmp_path_factory.mktemp("learning")
    bag, ct, cal, _ = lh.unseen_patient(d, DURATION)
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
    # The reason names what is missing: the hip center's SCoRE and its samples.
    assert "hip center" in r.message and "SCoRE" in r.message and "samples" in r.message, r.message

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
    assert not early.success and "hip center" in early.message, early.message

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
    sweeps = int(DURATION / SWEEP)
    assert sorted(live) == list(range(sweeps)), sorted(live)
    assert all(len(by_sweep[k]) == SWEEP * RATE for k in live), {k: len(v) for k, v in by_sweep.items()}
    above = {k: e for k, e in live.items() if k >= 1 and e > offline + TOLERANCE}

    # (iii) apply: the parameters become the last estimate (the errors above were all
    # collected before it; their verdict comes last so that both are always checked)
    params = lh.param_client(harness)
    before = lh.dump_params(params)
    events = lh.parameter_events_collector(harness)
    r = apply(client)
    assert r.success, r.message
    print(f"apply_calibration: {r.message}")
    got = dict(zip(APPLIED, lh.get_params(params, APPLIED)))
    dump = lh.dump_params(params)
    want = {
        "coupling.flexion_knots": list(last.flexion_knots),
        "coupling.sliding_knots": list(last.sliding_knots),
        "coupling.medial_knots": list(last.medial_knots),
        "coupling.gap_knots": list(last.gap_knots),
        "calibration.pelvis.hip_center": [last.hip_center.x, last.hip_center.y, last.hip_center.z],
    }

    def agrees(name, value):
        return (value is not None and len(value) == len(want[name])
                and max(abs(a - b) for a, b in zip(value, want[name])) <= 1e-12)

    for name in APPLIED:
        assert agrees(name, got[name]), f"{name}: GetParameters {got[name]} vs knee_calibration {want[name]}"
        assert agrees(name, dump.get(name)), f"{name}: dump {dump.get(name)} vs knee_calibration {want[name]}"
    others = {n: (before[n], dump.get(n)) for n in before if n not in APPLIED and dump.get(n) != before[n]}
    assert set(dump) == set(before) and not others, (sorted(set(dump) ^ set(before)), others)

    # /parameter_events: every applied name whose value changed is announced with the new
    # value (an unchanged one need not be); the unseen patient's hip center and sliding must.
    # One atomic request is one event, as rcl publishes it, so that a listener never holds
    # knots of one grid with values of another (checked last, below).
    changed = [n for n in APPLIED if not agrees(n, before[n])]
    assert "calibration.pelvis.hip_center" in changed and "coupling.sliding_knots" in changed, changed
    lh.wait_until(lambda: set(changed) <= {n for e in events.msgs() for n in lh.event_values(e)}, 5.0)
    evs = events.msgs()
    announced = {}
    for e in evs:
        announced.update(lh.event_values(e))
    print(f"parameter events: {len(evs)}, names per event {[sorted(lh.event_values(e)) for e in evs]}")
    for name in changed:
        assert agrees(name, announced.get(name)), \
            f"{name}: /parameter_events {announced.get(name)} vs knee_calibration {want[name]}"
    stray = sorted(n for n in announced if n not in APPLIED)
    assert not stray, f"apply announced other parameters: {stray}"
    hip_shift = math.dist(got["calibration.pelvis.hip_center"], session["hip_center"])
    print(f"learned hip center vs offline file: {1e3 * hip_shift:.4f} mm")
    assert hip_shift <= HIP_TOLERANCE

    # (ii) the verdict
    assert not above, (
        "live coupled error above the offline calibrated "
        f"{1e3 * offline:.3f} mm + {1e3 * TOLERANCE:.1f} mm in sweeps "
        + ", ".join(f"{k}: {1e3 * e:.3f} mm" for k, e in above.items()))

    # (iv) the atomic announcement
    whole = [e for e in evs if set(changed) <= set(lh.event_values(e))]
    assert whole, (f"no single ParameterEvent carries all of {changed}: the apply was announced "
                   f"as {len(evs)} events {[sorted(lh.event_values(e)) for e in evs]}")
