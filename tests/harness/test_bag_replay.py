"""Bag replay: the live node's /leg/model_error stream equals `leg_dh replay` of the same bag.

`leg_dh simulate --duration 10` writes X.mcap and X.yaml; the same tracking messages are
rewritten into a rosbag2 directory by Python `rosbags` (as tests/python/test_bag_interop.py
does). Each bag is played by bag_player.py (independent readers, recorded timing, recorded
header stamps) into a node started with X.yaml; every model_error is matched to the
offline errors.csv row with the same header stamp (column `stamp`): same count, every error
component, norm, bound and measured angle within 1e-9.
"""

import csv
import importlib.util
import subprocess

import pytest

import legdh_harness as lh

TOL = 1e-9
DURATION = 10
VECTOR_COLS = [f"{v}_{a}" for v in ("knee_error", "foot_error") for a in "xyz"]
SCALAR_COLS = ["knee_error_norm", "foot_error_norm", "foot_error_coupled_norm", "uncertainty_bound"]


def _interop():
    path = lh.ROOT / "tests" / "python" / "test_bag_interop.py"
    spec = importlib.util.spec_from_file_location("legdh_bag_interop", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def csv_stamp_ns(text):
    sec, _, frac = text.partition(".")
    return int(sec) * 1_000_000_000 + int((frac + "000000000")[:9])


def offline(bag, config, out):
    subprocess.run([lh.leg_dh_bin(), "replay", str(bag), "--config", str(config), "--out", str(out),
                    "--no-plots"], check=True, capture_output=True, text=True, timeout=300)
    with open(out / "errors.csv", newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def session(tmp_path_factory, node_bin):
    d = tmp_path_factory.mktemp("session")
    bag = d / "X.mcap"
    subprocess.run([node_bin, "simulate", "--out", str(bag), "--duration", str(DURATION), "--seed", "11"],
                   check=True, capture_output=True, timeout=300)
    rosbags_dir = d / "X_rosbags"
    _interop().rewrite_with_rosbags(bag, rosbags_dir)
    return {"dir": d, "mcap": bag, "rosbags": rosbags_dir, "yaml": d / "X.yaml"}


def model_error_row_diff(msg, row):
    worst = 0.0
    got = {
        "knee_error_x": msg.knee_error.x, "knee_error_y": msg.knee_error.y, "knee_error_z": msg.knee_error.z,
        "foot_error_x": msg.foot_error.x, "foot_error_y": msg.foot_error.y, "foot_error_z": msg.foot_error.z,
        "knee_error_norm": msg.knee_error_norm, "foot_error_norm": msg.foot_error_norm,
        "foot_error_coupled_norm": msg.foot_error_coupled_norm, "uncertainty_bound": msg.uncertainty_bound,
    }
    for j in lh.JOINTS:
        got[j] = getattr(msg.measured_angles, j)
    for k, v in got.items():
        worst = max(worst, abs(v - float(row[k])))
    flags_ok = (str(msg.within_bound).lower() == row["within_bound"].lower()
                and sorted(msg.out_of_limits) == sorted(x for x in row["out_of_limits"].split(";") if x))
    return worst, flags_ok


@pytest.mark.parametrize("which", ["mcap", "rosbags"])
def test_live_model_error_matches_offline_replay(harness, node_factory, session, which, tmp_path):
    rows = offline(session[which], session["yaml"], tmp_path / "offline")
    assert len(rows) == DURATION * 120, len(rows)
    by_stamp = {csv_stamp_ns(r["stamp"]): r for r in rows}
    assert len(by_stamp) == len(rows), "offline stamps are not unique"

    # The numbers over DDS are what this test checks; staleness is test_node_tracking's. A
    # Python player on a busy machine can stall past the 50 ms default (seen in CI: 61 ms),
    # and the node then rightly computes nothing from the late body, which the offline
    # replay (stamps, not arrival) cannot know. Hence a timeout no player stall reaches.
    node = node_factory(session["yaml"], extra_args=("-p", "tracking_timeout:=1.0"))
    harness.handshake(inputs=("pelvis", "femur", "tibia"), outputs=("model_error",))
    col = harness.col["model_error"]
    summary = lh.play_bag(harness, session[which], 1.0, DURATION + 60)
    print(f"player ({which}): {summary}")
    col.wait_count(len(rows), 5.0)
    lh.time.sleep(0.3)
    msgs = col.msgs()
    live = {}
    for m in msgs:
        live.setdefault(lh.stamp_ns(m.header.stamp), []).append(m)
    dup = [s for s, v in live.items() if len(v) > 1]
    missing = sorted(set(by_stamp) - set(live))
    extra = sorted(set(live) - set(by_stamp))
    assert not dup, f"{len(dup)} stamps published twice"
    assert not missing and not extra, (
        f"live {len(msgs)} vs offline {len(rows)} samples: {len(missing)} missing "
        f"(first {missing[:5]}), {len(extra)} extra (first {extra[:5]}); player {summary}\n{node.logs()}")
    frames = {m.header.frame_id for m in msgs}
    worst, bad_flags = 0.0, []
    for s, (m,) in live.items():
        w, ok = model_error_row_diff(m, by_stamp[s])
        worst = max(worst, w)
        if not ok:
            bad_flags.append(s)
    print(f"{which}: {len(msgs)} samples match by stamp, worst |live - offline| = {worst:.2e}; frames {frames}")
    assert worst < TOL, f"worst difference {worst:.3e}"
    assert not bad_flags, f"{len(bad_flags)} samples differ in within_bound/out_of_limits"
    assert len(frames) == 1 and "" not in frames
