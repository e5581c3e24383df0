"""Limits that hold over time, over real DDS: a burst after a pause, stale and bad command
stamps, the first target against the measured foot pose, a frozen node's backlog, and one
node per name.

Every figure a test relies on comes from Pinocchio on the generated URDF (the Oracle), the
harness's own clock, or the node's documented defaults (max_foot_step 20 mm, max_foot_speed
0.5 m/s, max_foot_rotation_step 0.1 rad, command_max_delay 0.1 s).
"""

import os
import signal
import time

import numpy as np
import pytest

import legdh_harness as lh

STEP, SPEED = 0.020, 0.5
QUIET = 0.5


@pytest.fixture
def strict_params(tmp_path):
    """The defaults, command_max_delay included (the harness's usual params relax it)."""
    return lh.write_params(tmp_path / "strict.yaml", relaxed=False)


@pytest.fixture
def node(harness, node_factory, strict_params):
    n = node_factory(strict_params)
    harness.handshake(inputs=("angles",), outputs=("foot_target", "diagnostics"))
    return n


@pytest.fixture
def oracle(strict_params, urdf_of):
    return lh.Oracle(urdf_of(strict_params))


check = lh.check_foot


def rejections(harness, start, n, timeout=3.0):
    """The first commands status from /diagnostics message `start` on counting >= n
    rejections."""
    return lh.commands_status(harness, start, lambda s: int(s["values"].get("rejected", "0")) >= n, timeout)


def test_a_burst_after_a_pause_moves_at_most_one_step(harness, node, oracle):
    """The straight leg, 2 s of nothing, then 40 commands back to back, each 0.023 rad more
    hip flexion (19 mm of foot travel each). A pause earns no credit: the first goes out,
    every later one is refused."""
    straight = {}
    check(harness.command(straight, stamp=300_000_000_000), oracle, straight)
    p0 = lh.pose_arrays(harness.col["foot_target"].msgs()[-1])[0]
    time.sleep(2.0)
    burst = [{"hip_flexion": 0.023 * (k + 1)} for k in range(40)]
    step = float(np.linalg.norm(oracle.foot(burst[0])[0] - oracle.foot(straight)[0]))
    assert 0.018 < step < STEP, step  # one step each, under max_foot_step alone
    targets = harness.col["foot_target"]
    n0 = len(targets)
    start = len(harness.col["diagnostics"])
    t0 = time.monotonic()
    for k, values in enumerate(burst):
        harness.pub["angles"].publish(harness.angles_msg(values, stamp=300_000_000_001 + k))
    sent_in = time.monotonic() - t0
    s = rejections(harness, start, 39)
    time.sleep(QUIET)
    got = targets.msgs(n0)
    assert s is not None, f"39 rejections not counted within 3 s; {len(got)} targets\n{node.logs()}"
    assert len(got) == 1, f"{len(got)} of 40 burst commands (sent in {sent_in * 1e3:.1f} ms) went out"
    check(got[0], oracle, burst[0])
    moved = max(float(np.linalg.norm(lh.pose_arrays(m)[0] - p0)) for m in got)
    assert moved <= STEP + SPEED * sent_in + 1e-9, moved
    reason = s["values"].get("last_rejection", "")
    assert "max_foot_speed" in reason or "max_foot_step" in reason, reason
    print(f"burst of 40 in {sent_in * 1e3:.1f} ms: 1 target ({moved * 1e3:.1f} mm), 39 refused: {reason}")


def test_stale_and_bad_stamps_are_refused_and_the_stream_goes_on(harness, node, oracle):
    """A 50 Hz stream stamped on the harness's clock is answered; a command arriving 0.3 s
    later than its stamp says (the stream's arrive within ms), one stamped 2 s before it was
    sent, one 1 s backwards of the last, a repeated stamp, a zero stamp and nanosec 4e9 each
    give no target, are counted with their rule, and the stream goes on."""
    from builtin_interfaces.msg import Time

    values = {"knee_flexion": 0.01}
    for k in range(20):
        check(harness.command(values, stamp=310_000_000_000 + k, pace=0.02), oracle, values)
    targets = harness.col["foot_target"]

    def delayed():
        # Stamped 50 ms after the last command but arriving 350 ms after it: 300 ms later
        # than the stream's commands arrive, and not after a silence (the stamps continue).
        last = harness._last_real
        time.sleep(0.35)
        return lh.make_stamp(last + 50_000_000)

    cases = {
        "delayed 0.3 s": delayed,
        "2 s old": lambda: lh.make_stamp(time.time_ns() - 2_000_000_000),
        "1 s backwards": lambda: lh.make_stamp(harness._last_real - 1_000_000_000),
        "repeated": lambda: lh.make_stamp(harness._last_real),
        "zero": lambda: Time(),
        "nanosec 4e9": lambda: Time(sec=int(time.time()), nanosec=4_000_000_000),
    }
    for n, (what, stamp) in enumerate(cases.items(), start=1):
        n0 = len(targets)
        start = len(harness.col["diagnostics"])
        time.sleep(0.02)
        harness.pub["angles"].publish(harness.angles_msg(values, stamp=stamp()))
        s = rejections(harness, start, n)
        assert s is not None, f"{what}: not counted as a rejection\n{node.logs()}"
        assert len(targets) == n0, f"{what}: a foot target went out"
        why = s["values"].get("last_rejection", "")
        assert ("command_max_delay" if what.startswith("delayed") else "header.stamp") in why, (what, why)
        print(f"{what}: {why}")
        check(harness.command(values, stamp=311_000_000_000 + n, pace=0.02), oracle, values)
    log = node.stderr_text()
    assert "command_max_delay" in log and "header.stamp" in log, log[-3000:]


def test_the_first_target_is_judged_against_the_measured_foot_pose(harness, node_factory, strict_params):
    """Tracking fresh at the straight leg: a first command with hip_rotation 0.69 and
    knee_rotation 0.52 turns the foot 1.21 rad about its own axis and moves it 0 mm. It is
    refused by max_foot_rotation_step, judged from the measured foot."""
    oracle = lh.Oracle(lh.urdf_for(strict_params, strict_params.with_suffix(".urdf")))
    node = node_factory(strict_params)
    harness.handshake(inputs=("angles", "pelvis", "femur", "tibia"), outputs=("foot_target", "diagnostics"))
    turn = {"hip_rotation": 0.69, "knee_rotation": 0.52}
    (p0, r0), (p1, r1) = oracle.foot({}), oracle.foot(turn)
    assert np.linalg.norm(p1 - p0) < 1e-9 and abs(lh.rotation_angle(r0, r1) - 1.21) < 1e-9
    tracker = lh.SyntheticTracker(oracle, lh.homogeneous(np.eye(3), np.array([1.0, 2.0, 1.0])))
    with lh.TrackerThread(harness, tracker, {}):
        assert lh.wait_until(lambda: len(harness.col["model_error"]) > 5, 5.0), "tracking is not measured"
        start = len(harness.col["diagnostics"])
        got = harness.command(turn, stamp=320_000_000_000, timeout=QUIET)
        s = rejections(harness, start, 1)
    assert got is None, "a 1.21 rad first turn of the foot went out with tracking fresh"
    reason = s and s["values"].get("last_rejection", "")
    assert reason and "max_foot_rotation_step" in reason and "measured foot" in reason, reason
    print(reason)


def dds_threads(pid):
    """The names of the process's RustDDS threads (event loops and discovery)."""
    names = []
    for t in os.listdir(f"/proc/{pid}/task"):
        try:
            with open(f"/proc/{pid}/task/{t}/comm") as f:
                names.append(f.read().strip())
        except FileNotFoundError:
            pass
    return sorted(n for n in names if n.startswith("RustDDS"))


@pytest.mark.parametrize("stop_s", [0.01, 2.0])
def test_a_frozen_node_executes_no_backlog(harness, node, stop_s):
    """Commands at 100 Hz, tiny steps stamped on the harness's clock; the node is stopped
    (SIGSTOP, as job control, a freezer or a debugger does) for 10 ms or 2 s while they keep
    coming. After SIGCONT every DDS thread is still there, no target older than
    command_max_delay (plus the delivery time) goes out, the live stream is answered again
    and /diagnostics goes on. (Without vendor/rustdds/patches/0001-retry-poll-on-eintr.patch
    RustDDS's event loops end on the EINTR of the stop, and the thawed node hears nothing.)"""
    threads = dds_threads(node.pid)
    assert len(threads) == 2, threads  # one participant: its event loop and discovery
    targets = harness.col["foot_target"]
    sent = {}

    def send(k):
        m = harness.angles_msg({"knee_flexion": 1e-4 * (k % 50)}, stamp=330_000_000_000 + k)
        sent[330_000_000_000 + k] = time.time_ns()
        harness.pub["angles"].publish(m)

    k = 0
    for _ in range(50):
        send(k)
        k += 1
        time.sleep(0.01)
    assert lh.wait_until(lambda: len(targets) >= 40, 3.0), "the stream is not answered"
    os.kill(node.pid, signal.SIGSTOP)
    try:
        stopped = time.time_ns()
        for _ in range(max(1, round(stop_s / 0.01))):
            send(k)
            k += 1
            time.sleep(0.01)
    finally:
        os.kill(node.pid, signal.SIGCONT)
    thawed = time.time_ns()
    n0 = len(targets)
    d0 = len(harness.col["diagnostics"])
    for _ in range(50):
        send(k)
        k += 1
        time.sleep(0.01)
    time.sleep(QUIET)
    late = [(tag, (thawed - sent[tag]) / 1e9) for tag in (lh.stamp_ns(m.header.stamp) for m in targets.msgs(n0))
            if stopped <= sent[tag] <= thawed - 150_000_000]
    assert not late, f"{len(late)} stale targets after the thaw, e.g. sent {late[0][1]:.2f} s before it"
    assert len(targets) - n0 >= 40, f"only {len(targets) - n0} targets after the thaw\n{node.logs()}"
    assert harness.col["diagnostics"].wait_count(d0 + 1, 2.5) > d0, "no /diagnostics after the thaw"
    assert dds_threads(node.pid) == threads, f"DDS threads {threads} before, {dds_threads(node.pid)} after"


def test_a_second_node_of_the_same_name_exits(harness, node_factory, strict_params, tmp_path):
    """A second /leg_dh in the same domain finds the first in the ROS graph after
    startup_discovery_wait, names its participant, exits non-zero, and publishes nothing;
    the first goes on answering, once per command."""
    first = node_factory(strict_params)
    harness.handshake(inputs=("angles",), outputs=("foot_target",))
    first.wait_up()
    second = node_factory(strict_params, name="second")
    rc = second.proc.wait(timeout=15)
    err = second.stderr_text()
    assert rc != 0, err
    assert "another node named /leg_dh is running (DDS participant " in err, err
    assert " up (domain " not in err, err
    targets = harness.col["foot_target"]
    n0 = len(targets)
    assert harness.command({"knee_flexion": 0.01}, stamp=340_000_000_000) is not None
    time.sleep(QUIET)
    assert len(targets) - n0 == 1, f"{len(targets) - n0} targets for one command"
    assert first.running()
