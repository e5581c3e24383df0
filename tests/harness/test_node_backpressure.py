"""A subscriber that stops acknowledging must not stall the node.

RustDDS 0.15.1 gives a reliable writer a send window of 8,192 samples and refuses new
ones while one matched reliable reader has that many unacknowledged. A hung controller (here: a subscriber process stopped with SIGSTOP) fills
it. The node must then keep handling every input at once (it publishes with
`WhenFull::Fail` rather than waiting 100 ms per sample on its one event-loop thread), say
on /diagnostics that foot targets are not being sent, not flood its log, and send again
once the reader acknowledges, or, if it never does, replace the writer after
target_writer_reset_after. A target that was not sent does not become the step limit's
reference (tested without DDS in src/node/core.rs).
"""

import os
import signal
import subprocess
import sys
import threading
import time

import pytest

import legdh_harness as lh

HERE = os.path.dirname(os.path.abspath(__file__))
# RustDDS 0.15.1's reliable send window (DEFAULT_WRITER_MAX_SAMPLES: ros2-client sets no
# ResourceLimits, and RustDDS does not size the window by the history depth).
WINDOW = 8192
EXTRA = 300


@pytest.fixture
def stalled_subscriber(dds_ok, domain_id):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    proc = subprocess.Popen([sys.executable, os.path.join(HERE, "stalled_subscriber.py"), lh.TOPICS["foot_target"]],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env)
    lines = []
    reader = threading.Thread(target=lambda: [lines.append(ln.strip()) for ln in proc.stdout], daemon=True)
    reader.start()
    try:
        yield proc, lines
    finally:
        try:
            os.kill(proc.pid, signal.SIGCONT)
        except ProcessLookupError:
            pass
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)


def stop_and_fill_the_window(harness, proc, lines, node):
    """Makes sure the extra subscriber is one of the writer's readers, SIGSTOPs it and
    sends WINDOW + EXTRA commands (tiny steps, all accepted): the first WINDOW fill the
    send window, the rest cannot be sent. Returns (the target count before, when the
    flood ended)."""
    assert lh.wait_until(lambda: "matched" in lines, 15), "the extra subscriber never matched the node"
    # Until the node's writer has the extra reader too: it receives a target.
    k = 0
    deadline = time.monotonic() + 15
    while not any(ln.startswith("got") for ln in lines) and time.monotonic() < deadline:
        k += 1
        harness.command({"knee_flexion": 1e-4}, stamp=1_000_000_000 + k, timeout=0.2)
    assert any(ln.startswith("got") for ln in lines), f"the extra subscriber got no target\n{node.logs()}"
    time.sleep(0.3)  # its acknowledgements arrive; the window starts empty
    os.kill(proc.pid, signal.SIGSTOP)
    before = len(harness.col["foot_target"])
    for i in range(WINDOW + EXTRA):
        harness.pub["angles"].publish(harness.angles_msg({"knee_flexion": 1e-4 + 1e-6 * (i % 100)},
                                                         stamp=2_000_000_000 + i))
        if i % 500 == 499:
            time.sleep(0.02)  # lets the harness's own reader keep up
    return before, time.monotonic()


def test_a_stalled_foot_target_subscriber_does_not_stall_the_node(harness, node_factory, params_file,
                                                                  stalled_subscriber):
    proc, lines = stalled_subscriber
    node = node_factory(params_file)
    harness.handshake(inputs=("angles",), outputs=("foot_target", "diagnostics"))
    targets = harness.col["foot_target"]
    before, flood_end = stop_and_fill_the_window(harness, proc, lines, node)

    # Still responsive: a bad command right after the flood is refused and diagnosed at once
    # (with ros2-client's default 100 ms wait per unsendable target it queued behind EXTRA
    # of them, ~EXTRA / 10 s).
    start = len(harness.col["diagnostics"])
    harness.send_angles({"knee_flexion": float("nan")}, stamp=3_000_000_000)
    r = lh.commands_status(harness, start, lambda s: int(s["values"]["rejected"]) >= 1, 10.0)
    took = time.monotonic() - flood_end
    assert r is not None, f"the NaN command sent after the flood was not diagnosed within 10 s\n{node.logs()}"
    print(f"NaN command diagnosed {took * 1000:.0f} ms after the flood ended")
    assert took < 1.0, f"the node took {took:.2f} s to answer with its send window full"
    s = lh.commands_status(harness, start, lambda s: int(s["values"].get("not_sent", "0")) >= EXTRA, 3.0)
    assert s is not None, f"no commands status counting {EXTRA} targets not sent: {r}\n{node.logs()}"
    not_sent = int(s["values"]["not_sent"])
    assert EXTRA <= not_sent <= EXTRA + 10, s  # a few may have been unacknowledged at the stop
    # The status says why while targets are not going out (the NaN's rejection came last).
    start = len(harness.col["diagnostics"])
    harness.send_angles({"knee_flexion": 1e-4}, stamp=3_000_000_001)
    s = lh.commands_status(harness, start, lambda s: "not sent" in s["message"], 3.0)
    assert s is not None and s["level"] == lh.WARN, s
    not_sent += 1
    assert int(s["values"]["not_sent"]) == not_sent, s
    got = len(targets) - before
    print(f"{got} targets reached the harness; status: {s['message']}")
    assert got <= WINDOW, "more than the send window went out while a reader acknowledged nothing"

    # The stalled reader resumes and acknowledges: targets flow again, and the status says so.
    os.kill(proc.pid, signal.SIGCONT)
    answered = None
    deadline = time.monotonic() + 15
    k = 0
    while answered is None and time.monotonic() < deadline:
        k += 1
        answered = harness.command({"knee_flexion": 1e-4}, stamp=4_000_000_000 + k, timeout=0.2)
    assert answered is not None, f"no foot target within 15 s of the reader resuming\n{node.logs()}"
    start = len(harness.col["diagnostics"])
    ok = lh.commands_status(harness, start, lambda s: s["level"] == lh.OK, 3.0)
    # (Retries sent before the resumed reader's first acknowledgement may add to the count.)
    assert ok is not None and int(ok["values"]["not_sent"]) >= not_sent, ok

    # No log line per unsendable target: one when sending stops, one when it resumes.
    log = node.stderr_text()
    warned = [ln for ln in log.splitlines() if "foot_target" in ln and "not sent" in ln]
    assert 1 <= len(warned) <= 5, f"{len(warned)} log lines about unsent targets:\n" + "\n".join(warned[:10])


RESET_AFTER = 1.0  # s: target_writer_reset_after in the next test (the default is 5 s)


def test_a_subscriber_that_never_acknowledges_gets_a_new_writer(harness, node_factory, tmp_path,
                                                                 stalled_subscriber):
    """The end state of the flood wedge, made on purpose. A capture of the wedge showed a
    matched Fast DDS reader asking for the same repairs every 100 ms and never accepting
    them, so the writer's window stayed full and no subscriber got a target again; here
    the reader that never acknowledges is a stopped process. After
    target_writer_reset_after of a full window the node replaces its writer: the harness's
    reader, which does acknowledge, gets targets again while the stopped one stays
    stopped, and /diagnostics counts the reset."""
    proc, lines = stalled_subscriber
    node = node_factory(lh.write_params(tmp_path / "reset.yaml",
                                        f"    target_writer_reset_after: {RESET_AFTER}\n"))
    harness.handshake(inputs=("angles",), outputs=("foot_target", "diagnostics"))
    before, flood_end = stop_and_fill_the_window(harness, proc, lines, node)
    got_in_flood = len(harness.col["foot_target"]) - before
    assert got_in_flood <= WINDOW, "more than the send window went out while a reader acknowledged nothing"

    # One command every 0.1 s: refused while the window is full; then the writer is
    # replaced, and once the harness's reader has matched the new one, answered.
    answered = None
    k = 0
    deadline = time.monotonic() + RESET_AFTER + 15
    while answered is None and time.monotonic() < deadline:
        k += 1
        answered = harness.command({"knee_flexion": 1e-4 + 1e-6 * (k % 100)}, stamp=5_000_000_000 + k,
                                   timeout=0.1)
    took = time.monotonic() - flood_end
    assert answered is not None, (f"no foot target within {RESET_AFTER + 15:.0f} s of the window filling "
                                  f"\n{node.logs()}")
    print(f"{got_in_flood} targets during the flood; answered again {took:.2f} s after it, "
          f"after {k} commands")
    with open(f"/proc/{proc.pid}/stat") as f:
        assert f.read().split(")")[-1].split()[0] == "T", "the stalled subscriber is no longer stopped"
    assert k > 1, "the first command after the flood was answered: the window was not full"

    start = len(harness.col["diagnostics"])
    harness.command({"knee_flexion": 1e-4}, stamp=6_000_000_000, timeout=1.0)
    s = lh.commands_status(harness, start, lambda s: s["level"] == lh.OK, 3.0)
    assert s is not None, f"no OK commands status after the reset\n{node.logs()}"
    resets = int(s["values"]["writer_resets"])
    # One per RESET_AFTER of refusals at most (the new writer gets its own).
    assert 1 <= resets <= int(took / RESET_AFTER) + 1, s
    assert int(s["values"]["not_sent"]) >= EXTRA, s
    log = node.stderr_text()
    assert "replaced the writer" in log, log[-2000:]
    # Each replaced writer's SEDP dispose unmatched it at the harness's Fast DDS reader
    # (it carries the key hash, vendor/rustdds/PATCHES.md): only the current one is seen.
    count = harness.sub["foot_target"]
    assert lh.wait_until(lambda: count.get_publisher_count() == 1, 3.0), \
        f"{count.get_publisher_count()} foot-target publishers after {resets} writer resets"
