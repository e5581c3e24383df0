"""Time faults in the tracking stream: each is counted by kind and WARN on /diagnostics,
and model_error comes back within a few samples without the tracker pausing.

The tracker is synthetic (legdh_harness.SyntheticTracker, poses that agree with the model),
published by the harness itself at 100 Hz with its clock's stamps (`shift` added). Each
fault is a handful of instants; the node's policies (README, tracking) give the counts:

- one pelvis pose stamped 2^31 - 1 s: 1 future stamp, only that sample lost;
- the clock stepping back 1 s for good: pelvis and femur of the first instant behind the
  other bodies (2 past stamps), the tibia follows the majority (1 clock step);
- three instants of zero stamps: 9 zero stamps;
- one instant sent twice: 3 duplicate stamps;
- one pelvis pose with a 300-byte frame_id: 1 refused;
- the pelvis 1000 s ahead for 100 instants: 100 future stamps, then back in step.

Between faults the stream goes on (normal instants while waiting for the WARN), so the
node never sees the tracker pause.

Pacing (10 ms) and reliable publishers keep every pose (the node's tracking subscription is
best effort). "Comes back": the last 10 of the 20 instants after each fault all give a
model_error (matched by stamp).
"""

import time

import numpy as np
import pytest

import legdh_harness as lh

PERIOD = 0.01
VALUES = {"hip_flexion": 0.3, "knee_flexion": 0.5}
PELVIS = lh.homogeneous(np.eye(3), np.array([0.1, 0.2, 1.0]))


@pytest.fixture
def tracked(dds_ok, domain_id, node_factory, tmp_path, urdf_of):
    params = lh.write_params(tmp_path / "p.yaml",
                             "    calibration:\n      pelvis:\n        hip_center: [0.0, 0.0, 0.0]\n"
                             "        model_frame_orientation: [0.0, 0.0, 0.0, 1.0]\n")
    h = lh.Harness(domain_id)
    try:
        node = node_factory(params)
        h.handshake(inputs=("pelvis", "femur", "tibia"), outputs=("model_error", "diagnostics"))
        yield h, node, lh.SyntheticTracker(lh.Oracle(urdf_of(params)), PELVIS, frame_id="world")
    finally:
        h.close()


class Stream:
    def __init__(self, h, st):
        self.h, self.st, self.shift = h, st, 0

    def now(self):
        return self.h.node.get_clock().now().nanoseconds + self.shift

    def instant(self, stamps=None, frame=None):
        """One instant; `stamps`: {body: stamp} overrides. Returns the femur's stamp."""
        t = self.now()
        msgs = self.st.messages(VALUES, t)
        for body in ("pelvis", "femur", "tibia"):
            m = msgs[body]
            if stamps and body in stamps:
                m.header.stamp = lh.make_stamp(stamps[body])
            if frame and body in frame:
                m.header.frame_id = frame[body]
            self.h.pub[body].publish(m)
        time.sleep(PERIOD)
        return t

    def normal(self, n):
        return [self.instant() for _ in range(n)]


def status(array):
    return lh.find_status(array, "track")


def check(h, node, key, want, stream):
    """After a fault, streaming on (the tracker never pauses): the status WARN with `key`
    == want, and of at least 20 normal instants the last 10 all give a model_error."""
    d = h.col["diagnostics"]
    start = len(d)
    stamps, got = [], None
    for _ in range(300):
        stamps.append(stream.instant())
        if got is None:
            got = d.wait_for(lambda a: (s := status(a)) is not None and s["level"] >= lh.WARN
                             and int(s["values"][key]) == want, 0.0, start=start)
        if got is not None and len(stamps) >= 20:
            break
    last = status(d.snapshot()[-1][1]) if len(d) else None
    assert got is not None, f"{key}: no WARN with {want}; last {last}\n{node.logs()}"
    # 100 ms more for the last ones' model_error to come, still streaming.
    stream.normal(10)
    seen = {lh.stamp_ns(m.header.stamp) for _, m in h.col["model_error"].snapshot()}
    missing = [s for s in stamps[-10:] if s not in seen]
    assert not missing, f"{key}: {len(missing)} of the last 10 samples unmeasured; {last}\n{node.logs()}"
    return status(got)


def test_time_faults_are_counted_warned_and_recovered_from(tracked):
    h, node, st = tracked
    s = Stream(h, st)
    s.normal(30)
    assert h.col["model_error"].wait_count(20, 3.0) >= 20, f"no model_error\n{node.logs()}"

    s.instant(stamps={"pelvis": (2**31 - 1) * 10**9})
    got = check(h, node, "future_stamps", 1, s)
    assert "pelvis" in got["values"]["last_fault"], got

    s.shift -= 10**9
    s.instant()
    got = check(h, node, "past_stamps", 2, s)
    assert int(got["values"]["clock_steps"]) == 1, got

    for _ in range(3):
        s.instant(stamps={"pelvis": 0, "femur": 0, "tibia": 0})
    check(h, node, "zero_stamps", 9, s)

    t = s.now()
    s.instant(stamps={b: t for b in ("pelvis", "femur", "tibia")})
    s.instant(stamps={b: t for b in ("pelvis", "femur", "tibia")})
    check(h, node, "duplicate_stamps", 3, s)

    s.instant(frame={"pelvis": "f" * 300})
    check(h, node, "frame_id_too_long", 1, s)

    for _ in range(100):
        s.instant(stamps={"pelvis": s.now() + 1000 * 10**9})
    got = check(h, node, "future_stamps", 101, s)
    assert "ahead of" in got["values"]["last_fault"], got

    final = status(h.col["diagnostics"].snapshot()[-1][1])["values"]
    assert int(final["queue_full"]) == 0 and int(final["out_of_order"]) == 0, final
    lines = [ln for ln in node.stderr_text().splitlines() if "tracking:" in ln]
    assert len(lines) <= 20, "\n".join(lines)
    assert node.running()
