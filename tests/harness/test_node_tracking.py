"""Tracking: model_error while poses arrive; /diagnostics WARN within 100 ms of the tracker
stopping, OK again when it resumes; with foot_target_frame set to the tracker's frame, foot
targets in it (test_node_target_frame.py has the rest of that contract).

Poses come from a simulated session bag (bag_player.read_bag, the independent reader),
published by the harness itself with sensor-data QoS (best effort), so this also checks that
a best-effort publisher matches the node's tracking subscriptions.

Margin: the target is WARN within 100 ms of the tracker stopping; the test allows
100 ms + 60 ms (DDS delivery on loopback is well under 1 ms; the rest is scheduling of the
node's timer, the harness's executor thread and the GIL on a loaded 2-core machine).
"""

import subprocess
import time

import numpy as np
import pytest

import bag_player
import legdh_harness as lh

WARN_WITHIN = 0.100
MARGIN = 0.060


@pytest.fixture(scope="module")
def sim(tmp_path_factory, node_bin):
    d = tmp_path_factory.mktemp("sim")
    bag = d / "S.mcap"
    subprocess.run([node_bin, "simulate", "--out", str(bag), "--duration", "6", "--seed", "21"],
                   check=True, capture_output=True, timeout=300)
    return {"bag": bag, "yaml": d / "S.yaml", "records": bag_player.read_bag(bag)}


@pytest.fixture
def node_args():
    return ()


@pytest.fixture
def tracked(dds_ok, domain_id, node_factory, sim, node_args):
    h = lh.Harness(domain_id, tracking_qos_reliable=False)
    try:
        node = node_factory(sim["yaml"], extra_args=node_args)
        h.handshake(inputs=("angles", "pelvis", "femur", "tibia"),
                    outputs=("foot_target", "model_error", "diagnostics"))
        yield h, node
    finally:
        h.close()


def tracking_status(array):
    return lh.find_status(array, "track")


def test_stale_tracking_goes_warn_and_recovers(tracked, sim):
    h, node = tracked
    recs = sim["records"]
    pubs = {t: h.pub[t.rsplit("/", 1)[1]] for t in bag_player.TRACKING}
    first, second = recs[: len(recs) // 2], recs[len(recs) // 2:]
    me = h.col["model_error"]
    diag = h.col["diagnostics"]

    stats = bag_player.play(first, pubs)
    t_stop = time.perf_counter_ns()  # just after the last pose
    n_first = len(me)
    assert n_first > 0.9 * len(first) / 3, f"{n_first} model_errors for {len(first) // 3} samples"
    d0 = len(diag)
    warn = diag.wait_for(lambda a: (s := tracking_status(a)) is not None and s["level"] >= lh.WARN,
                         2.0, start=d0)
    assert warn is not None, "tracking status never went WARN after the tracker stopped"
    t_warn = next(t for t, m in diag.snapshot(d0) if m is warn)
    took = (t_warn - t_stop) / 1e9
    s = tracking_status(warn)
    print(f"tracker stopped -> tracking {s['level']} after {took * 1e3:.1f} ms: {s}; play {stats}")
    assert took <= WARN_WITHIN + MARGIN, f"WARN came {took * 1e3:.1f} ms after the tracker stopped"
    assert s["level"] == lh.WARN, s
    assert "stale" in s["values"], s
    # Nothing is computed from stale data: no model_error arrives after the WARN.
    n_at_warn = sum(1 for t, _ in me.snapshot() if t <= t_warn)
    time.sleep(0.3)
    assert len(me) == n_at_warn, f"{len(me) - n_at_warn} model_errors after the tracking WARN"

    # Resume: OK again, and errors flow again.
    d1 = len(diag)
    import threading

    done = threading.Event()
    t = threading.Thread(target=lambda: (bag_player.play(second, pubs, stop=done.is_set)))
    t_resume = time.perf_counter_ns()
    t.start()
    try:
        ok = diag.wait_for(lambda a: (s := tracking_status(a)) is not None and s["level"] == lh.OK,
                           2.0, start=d1)
        assert ok is not None, "tracking status did not return to OK after the tracker resumed"
        t_ok = next(tt for tt, m in diag.snapshot(d1) if m is ok)
        print(f"tracker resumed -> OK after {(t_ok - t_resume) / 1e6:.1f} ms")
    finally:
        t.join(timeout=10)
        done.set()
    assert len(me) > n_first + 0.9 * len(second) / 3


def test_no_model_error_when_a_body_is_missing(tracked, sim):
    """Unpaired data (tibia never sent) yields no error sample."""
    h, _ = tracked
    recs = [r for r in sim["records"] if r[1] != "/tracking/tibia"][:240]
    pubs = {t: h.pub[t.rsplit("/", 1)[1]] for t in bag_player.TRACKING}
    bag_player.play(recs, pubs)
    time.sleep(0.3)
    assert len(h.col["model_error"]) == 0


def quat_matrix(q):
    return lh.quat_to_matrix(*q)


@pytest.mark.parametrize("node_args", [("-p", "foot_target_frame:=tracking")])
def test_foot_target_is_in_the_tracking_frame_while_tracking_is_fresh(tracked, sim, urdf_of, node_args):
    """foot_target_frame = the session's tracker frame ("tracking"); a static tracker (one
    pelvis sample of the session re-sent at 120 Hz with fresh stamps; femur and tibia are
    not sent, so no measured foot comes into it) and a command near the straight leg. The
    target must be T_track_pelvisbody * T_body_W * (Pinocchio foot in W), with the
    session's CT calibration of the pelvis, frame = the pose's frame_id."""
    import threading

    import yaml

    h, _ = tracked
    pelvis = next(f for _t, topic, f in sim["records"] if topic == "/tracking/pelvis")
    assert pelvis[2] == "tracking", pelvis[2]
    stop = threading.Event()

    def tracker():
        while not stop.is_set():
            now = h.node.get_clock().now().nanoseconds
            f = list(pelvis)
            f[0], f[1] = now // 10**9, now % 10**9
            h.pub["pelvis"].publish(bag_player.to_pose_stamped(tuple(f)))
            time.sleep(1 / 120)

    values = {"knee_flexion": 0.01, "hip_flexion": 0.005}
    th = threading.Thread(target=tracker, daemon=True)
    th.start()
    try:
        time.sleep(0.2)
        msg = h.command(values, stamp=30_000_000_000)
        assert msg is not None, "no foot target near the straight leg while the pelvis is tracked"
    finally:
        stop.set()
        th.join(timeout=5)
    assert msg.header.frame_id == pelvis[2], (msg.header.frame_id, pelvis[2])
    cal = yaml.safe_load(open(sim["yaml"]))["leg_dh"]["ros__parameters"]["calibration"]["pelvis"]
    r_track_body, p_track_body = quat_matrix(pelvis[4]), np.array(pelvis[3])
    r_body_w, p_body_w = quat_matrix(cal["model_frame_orientation"]), np.array(cal["hip_center"])
    w_from_pelvis = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # Rz(+pi/2)
    p_pel, r_pel = lh.Oracle(urdf_of(sim["yaml"])).foot(values)
    p_w, r_w = w_from_pelvis @ p_pel, w_from_pelvis @ r_pel
    p_want = r_track_body @ (r_body_w @ p_w + p_body_w) + p_track_body
    r_want = r_track_body @ r_body_w @ r_w
    p, r = lh.pose_arrays(msg)
    dp, dr = np.max(np.abs(p - p_want)), np.max(np.abs(r - r_want))
    print(f"foot target in {msg.header.frame_id}: |dp| {dp:.2e} m, |dR| {dr:.2e}")
    assert dp < 1e-9 and dr < 1e-9, (p, p_want)
