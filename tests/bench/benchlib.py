"""Shared pieces of the node benchmarks (tests/bench/bench_*.py).

Every benchmark runs inside a loopback-only namespace (launch_scripts/netns.sh; the scripts
refuse otherwise), starts `leg_dh node` (and, where it compares, tests/bench/rclpy_echo_fk.py)
as children on a fresh ROS_DOMAIN_ID, drives them from the rclpy harness
(tests/harness/legdh_harness.py), stops every child by pid at the end, prints a table and
writes a JSON file.
"""

from __future__ import annotations

import atexit
import json
import math
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(ROOT / "tests" / "harness"))

import legdh_harness as lh  # noqa: E402

_children: list = []


def _cleanup():
    for p in _children:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    for p in _children:
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=5)
    lh.NodeProcess.kill_all()


atexit.register(_cleanup)
signal.signal(signal.SIGTERM, lambda s, f: sys.exit(128 + s))


def setup(tag):
    lh.require_loopback_namespace(tag)
    domain = int(os.environ.get("ROS_DOMAIN_ID") or random.Random(os.getpid()).randint(1, 232))
    workdir = Path(os.environ.get("LEGDH_BENCH_DIR", ROOT / "out" / "bench"))
    workdir.mkdir(parents=True, exist_ok=True)
    return domain, workdir


def start_node(domain, workdir, params=None, extra_args=(), name="node", cpus=None):
    # The defaults as shipped (and parameters an older binary knows too).
    params = params or lh.write_params(workdir / f"{name}_params.yaml", relaxed=False)
    return lh.NodeProcess(params, domain, workdir, extra_args=extra_args, name=name, cpus=cpus).start()


def add_cpus_argument(ap):
    ap.add_argument("--node-cpus", type=lambda s: {int(c) for c in s.split(",")}, default=None,
                    metavar="LIST", help="pin the node's threads to these CPUs, e.g. 0 "
                    "(as LEG_DH_CPUS=0 launch_scripts/node.sh does)")


def start_echo(domain, topic_in="/echo/desired_joint_angles", topic_out="/echo/foot_target", depth=10):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    p = subprocess.Popen([sys.executable, str(HERE / "rclpy_echo_fk.py"), "--in", topic_in,
                          "--out", topic_out, "--depth", str(depth)],
                         stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env)
    _children.append(p)
    line = p.stdout.readline()
    if line.strip() != "ready":
        raise RuntimeError(f"echo node did not start: {line!r}")
    return p


def stop_child(p):
    if p.poll() is None:
        p.send_signal(signal.SIGINT)
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=5)
    return p.returncode


def trajectory(i, rate=120.0):
    """A smooth leg motion from the straight leg: foot steps under 2 mm at 120 Hz.

    The node's speed limits judge commands over arrival time (max_foot_speed 0.5 m/s,
    max_foot_angular_speed 2 rad/s, from the newest target at least 20 ms older); this path
    peaks at 0.22 m/s and 0.49 rad/s (Pinocchio, default patient), so commands that arrive
    bunched by scheduling (3 periods' motion within 20 ms of arrival) stay valid."""
    t = i / rate
    return {
        "hip_flexion": 0.2 * (1 - math.cos(2 * math.pi * t / 12)),
        "knee_flexion": 0.5 * (1 - math.cos(2 * math.pi * t / 8)),
        "hip_adduction": 0.05 * math.sin(2 * math.pi * t / 10),
        "knee_rotation": 0.1 * math.sin(2 * math.pi * t / 6),
    }


def paced(count, rate):
    """Yields i at `rate` Hz: sleep until ~1 ms before, then yield the GIL until due.

    The last millisecond must not be a bare busy-wait: it would hold the GIL, and the
    executor thread receiving the previous answer would wait for Python's switch interval
    (5 ms), which is then measured as the node's latency.
    """
    period = 1.0 / rate
    start = time.perf_counter() + 0.01
    for i in range(count):
        due = start + i * period
        left = due - time.perf_counter()
        if left > 0.001:
            time.sleep(left - 0.001)
        while time.perf_counter() < due:
            time.sleep(0)
        yield i


def percentile(sorted_vals, q):
    if not sorted_vals:
        return float("nan")
    k = min(len(sorted_vals) - 1, max(0, int(math.ceil(q * len(sorted_vals))) - 1))
    return sorted_vals[k]


def median(vals):
    s = sorted(vals)
    if not s:
        return float("nan")
    n = len(s)
    return s[n // 2] if n % 2 else 0.5 * (s[n // 2 - 1] + s[n // 2])


def proc_stat(pid):
    """(utime + stime in s, VmRSS KiB, VmHWM KiB) of a process."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    ticks = int(fields[11]) + int(fields[12])  # utime, stime (fields 14, 15)
    rss, hwm = lh.status_kib(pid, "VmRSS", "VmHWM")
    return ticks / os.sysconf("SC_CLK_TCK"), rss, hwm


def thread_times(pid):
    """{(tid, name): (on-CPU ns, context switches)} of a process's threads.

    From /proc/PID/task/TID/schedstat (ns, not clock ticks) and the voluntary + involuntary
    switch counts in .../status: which thread spends the CPU, and how often it wakes."""
    out = {}
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            base = f"/proc/{pid}/task/{tid}"
            name = Path(base, "comm").read_text().strip()
            run_ns = int(Path(base, "schedstat").read_text().split()[0])
            switches = sum(int(line.split()[1]) for line in Path(base, "status").read_text().splitlines()
                           if line.startswith(("voluntary_ctxt_switches", "nonvoluntary_ctxt_switches")))
        except (FileNotFoundError, ProcessLookupError):
            continue  # the thread ended between listdir and read
        out[(int(tid), name)] = (run_ns, switches)
    return out


def thread_delta(a, b, seconds):
    """Per-thread CPU % and wake-ups per second between two thread_times() readings."""
    rows = []
    for key, (run1, sw1) in sorted(b.items()):
        run0, sw0 = a.get(key, (0, 0))
        rows.append({"tid": key[0], "thread": key[1], "cpu_percent": 100 * (run1 - run0) / 1e9 / seconds,
                     "switches_per_s": (sw1 - sw0) / seconds})
    return rows


def table(rows, headers):
    widths = [max(len(str(h)), *(len(str(r[i])) for r in rows)) for i, h in enumerate(headers)]
    line = "  ".join(str(h).rjust(w) for h, w in zip(headers, widths))
    print(line)
    print("  ".join("-" * w for w in widths))
    for r in rows:
        print("  ".join(str(v).rjust(w) for v, w in zip(r, widths)))


def write_json(path, data):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data.setdefault("machine", {"nproc": os.cpu_count(), "loadavg": os.getloadavg(),
                                "uname": " ".join(os.uname())})
    path.write_text(json.dumps(data, indent=2) + "\n")
    print(f"wrote {path}")
