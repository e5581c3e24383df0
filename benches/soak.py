#!/usr/bin/env python3
"""Soak: the release node for N minutes with commands and tracking both at 120 Hz.

Commands go to leg/desired_joint_angles along a smooth path from the straight leg (the
shape of tests/harness/test_node_namespaces.py's `trajectory`: foot under 0.15 m/s and
0.3 rad/s, far inside max_foot_speed / max_foot_angular_speed); tracking poses for pelvis,
femur and tibia come from legdh_harness.SyntheticTracker at the same joint values, so the
three bodies always form one consistent leg. Commands and poses alternate half a period
apart, so a publish of three poses never sits between a command and its answer.

Three criteria, each printed with its figures; the exit code is 1 if any fails:
- zero lost: every command answered by exactly one foot target (matched by header stamp),
  every tracking sample (one stamp on all three bodies) by exactly one model_error;
- RSS growth (VmRSS of /proc/PID/status, sampled every few seconds) from the end of
  minute 1 to the end of the run under 1 MiB;
- latency (just before publish -> the harness's callback, both on time.perf_counter_ns,
  CLOCK_MONOTONIC in this process): the last minute's p99 within 20 % of the first's.

Run it with launch_scripts/soak.sh [MINUTES] (the loopback namespace, the ROS venv, and the
node and the harness on separate cores); a JSON file with every figure goes beside it.
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "bench"))

import benchlib as bl  # noqa: E402
import numpy as np  # noqa: E402

lh = bl.lh

RATE = 120.0
# The path repeats every 2 s, so the messages of one period are built once and restamped.
PERIOD_TICKS = 240
RSS_LIMIT_KIB = 1024
P99_DRIFT = 0.20
# The pelvis body in the tracker frame: 1 m up, turned a little about a skew axis.
PELVIS = lh.homogeneous(lh.axis_rotation([0.3, 0.5, 0.8], 0.4), np.array([0.2, -0.1, 1.0]))


def trajectory(i):
    """test_node_namespaces.py's path at phase 0.3: period 2 s, from the straight leg."""
    t = i / RATE
    phase = 0.3
    return {"knee_flexion": 0.05 * (1 - math.cos(math.pi * t)),
            "hip_flexion": 0.03 * math.sin(math.pi * t) * math.cos(phase),
            "hip_adduction": 0.02 * math.sin(math.pi * t) * math.sin(phase)}


class Answers:
    """Answers of one stream, matched by header stamp as they arrive (the executor thread).

    Only numbers are kept (no messages), so the harness's heap and its garbage collector's
    work stay flat over the run and cannot show up as the node's latency drift."""

    def __init__(self, t0_ns, minutes):
        self.t0_ns = t0_ns
        self.sent = {}        # stamp -> perf_counter_ns just before publish
        self.answered = set()
        self.duplicates = 0
        self.unknown = 0
        self.latency_ms = [[] for _ in range(minutes)]  # by the minute the command was sent

    def expect(self, stamp, t_ns):
        self.sent[stamp] = t_ns

    def __call__(self, msg, _info=None):
        t = time.perf_counter_ns()
        s = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        sent = self.sent.pop(s, None)
        if sent is None:
            if s in self.answered:
                self.duplicates += 1
            else:
                self.unknown += 1
            return
        self.answered.add(s)
        m = min(len(self.latency_ms) - 1, max(0, (sent - self.t0_ns) // 60_000_000_000))
        self.latency_ms[m].append((t - sent) / 1e6)


class Counted:
    """The stamps of one output stream (model_error), for exactly-once."""

    def __init__(self):
        self.seen = set()
        self.duplicates = 0

    def __call__(self, msg, _info=None):
        s = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if s in self.seen:
            self.duplicates += 1
        self.seen.add(s)


class LastDiagnostics:
    def __init__(self):
        self.last = None

    def __call__(self, msg, _info=None):
        self.last = msg


def rss_by_mapping(pid):
    """{mapping: Rss KiB} from /proc/PID/smaps: [heap], [stack], anonymous (malloc's
    per-thread arenas and thread stacks) or the file, to say where growth lives."""
    out, name = {}, None
    with open(f"/proc/{pid}/smaps") as f:
        for line in f:
            first = line.split(maxsplit=1)[0]
            if not first.endswith(":"):  # a mapping's header line: range perms offset dev inode [path]
                parts = line.split(maxsplit=5)
                name = parts[5].strip() if len(parts) == 6 else "[anon]"
            elif first == "Rss:":
                out[name] = out.get(name, 0) + int(line.split()[1])
    return out


def cpu_ticks():
    """(busy, steal, total) clock ticks of the whole machine from /proc/stat."""
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:]]
    idle = v[3] + v[4]
    return sum(v) - idle, v[7], sum(v)


def rss_at(samples, t):
    """The RSS sample nearest to t seconds."""
    return min(samples, key=lambda s: abs(s[0] - t))


def slope_kib_per_min(samples, t_from):
    pts = [(t, r) for t, r in samples if t >= t_from]
    if len(pts) < 2:
        return float("nan")
    ts = np.array([p[0] for p in pts]) / 60.0
    rs = np.array([p[1] for p in pts], dtype=float)
    return float(np.polyfit(ts, rs, 1)[0])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=int, default=10)
    ap.add_argument("--rss-every", type=float, default=2.0, metavar="S", help="RSS sample period")
    ap.add_argument("--json", default=None)
    bl.add_cpus_argument(ap)
    args = ap.parse_args()
    if args.minutes < 1:
        ap.error("--minutes must be at least 1")
    domain, workdir = bl.setup("soak")
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from leg_msgs.msg import ModelError

    params = lh.write_params(workdir / "soak_params.yaml")
    oracle = lh.Oracle(lh.urdf_for(params, workdir / "soak.urdf"))
    tracker = lh.SyntheticTracker(oracle, PELVIS)
    load_start = os.getloadavg()
    node = bl.start_node(domain, workdir, params=params, name="soak", cpus=args.node_cpus)
    h = lh.Harness(domain, name="legdh_soak", collect=())
    try:
        node.wait_up(20)
        # Own callbacks in place of the Harness's collectors: they keep messages, these
        # keep numbers (see Answers).
        n_cmd = int(args.minutes * 60 * RATE)
        targets = Answers(0, args.minutes)
        errors = Counted()
        diag = LastDiagnostics()
        h.sub["foot_target"] = h.node.create_subscription(PoseStamped, h.topics["foot_target"], targets,
                                                          lh.qos(1000))
        h.sub["model_error"] = h.node.create_subscription(ModelError, h.topics["model_error"], errors,
                                                          lh.qos(1000))
        h.sub["diagnostics"] = h.node.create_subscription(DiagnosticArray, h.topics["diagnostics"], diag,
                                                          lh.qos(10))
        h.handshake(timeout=20, inputs=("angles", "pelvis", "femur", "tibia"),
                    outputs=("foot_target", "model_error", "diagnostics"))
        # One period of commands and poses, built once: the loop only restamps them.
        values = [trajectory(i) for i in range(PERIOD_TICKS)]
        cmds = [h.angles_msg(v) for v in values]
        poses = [tracker.messages(v, 0) for v in values]
        gc.collect()
        gc.freeze()  # the setup's objects are never scanned again

        pid = node.pid
        cpu0 = bl.proc_stat(pid)[0]
        machine0 = cpu_ticks()
        maps_base = None
        rss = []        # (s since start, VmRSS KiB)
        minutes = []    # per-minute node CPU, load
        sent_poses = 0
        tracking_stamps = set()
        stamp = time.time_ns()
        rss_every = max(1, int(args.rss_every * RATE))  # in ticks
        start = time.perf_counter_ns()
        targets.t0_ns = start
        last_minute = (start, cpu0)
        for k in bl.paced(2 * n_cmd, 2 * RATE):
            i = k // 2
            stamp = max(stamp + 1, time.time_ns())
            if k % 2 == 0:
                m = cmds[i % PERIOD_TICKS]
                m.header.stamp = lh.make_stamp(stamp)
                targets.expect(stamp, time.perf_counter_ns())
                h.pub["angles"].publish(m)
                continue
            for body, m in poses[i % PERIOD_TICKS].items():
                m.header.stamp = lh.make_stamp(stamp)
                h.pub[body].publish(m)
            tracking_stamps.add(stamp)
            sent_poses += 1
            if i % rss_every == 0:
                if not node.running():
                    print(f"the node exited ({node.proc.returncode}) after {i} commands\n{node.logs()}", flush=True)
                    break
                rss.append(((time.perf_counter_ns() - start) / 1e9, lh.status_kib(pid, "VmRSS")[0]))
                if maps_base is None and rss[-1][0] >= (60.0 if args.minutes >= 2 else 10.0):
                    maps_base = rss_by_mapping(pid)
            if (k + 1) % int(2 * RATE * 60) == 0:
                now, cpu = time.perf_counter_ns(), bl.proc_stat(pid)[0]
                minutes.append({"cpu_percent": 100 * (cpu - last_minute[1]) / ((now - last_minute[0]) / 1e9),
                                "loadavg": os.getloadavg(), "rss_kib": lh.status_kib(pid, "VmRSS")[0]})
                last_minute = (now, cpu)
                mi = len(minutes) - 1
                lat = sorted(targets.latency_ms[mi])
                print(f"minute {mi + 1}/{args.minutes}: {len(lat)} answers, p50 {bl.percentile(lat, 0.5):.3f} "
                      f"p99 {bl.percentile(lat, 0.99):.3f} ms, {len(errors.seen)} model_errors so far, "
                      f"RSS {minutes[-1]['rss_kib'] / 1024:.2f} MiB, node CPU {minutes[-1]['cpu_percent']:.2f} %, "
                      f"load {minutes[-1]['loadavg'][0]:.2f}", flush=True)
        if not node.running():
            print(f"the node is not running ({node.proc.returncode})\n{node.logs()}")
            return 1
        end_s = (time.perf_counter_ns() - start) / 1e9
        rss.append((end_s, lh.status_kib(pid, "VmRSS")[0]))
        maps_end = rss_by_mapping(pid)
        machine1 = cpu_ticks()
        lh.wait_until(lambda: not targets.sent and tracking_stamps <= errors.seen, 3.0)
        time.sleep(0.2)  # a late duplicate would arrive now
        load_end = os.getloadavg()
        alive = node.running()

        # --- criteria --------------------------------------------------------------------
        lost_cmd = len(targets.sent)
        unmeasured = len(tracking_stamps - errors.seen)
        foreign_errors = len(errors.seen - tracking_stamps)
        ok_lost = (lost_cmd == 0 and targets.duplicates == 0 and targets.unknown == 0
                   and unmeasured == 0 and errors.duplicates == 0 and foreign_errors == 0)
        base_t = 60.0 if args.minutes >= 2 else 10.0
        rss_base = rss_at(rss, base_t)
        rss_end = rss[-1]
        growth = rss_end[1] - rss_base[1]
        ok_rss = growth < RSS_LIMIT_KIB
        first = sorted(targets.latency_ms[0])
        last = sorted(targets.latency_ms[-1])
        p = {"first": {"p50": bl.percentile(first, 0.5), "p99": bl.percentile(first, 0.99),
                       "max": first[-1] if first else float("nan"), "n": len(first)},
             "last": {"p50": bl.percentile(last, 0.5), "p99": bl.percentile(last, 0.99),
                      "max": last[-1] if last else float("nan"), "n": len(last)}}
        drift = p["last"]["p99"] / p["first"]["p99"] - 1.0
        ok_lat = drift <= P99_DRIFT

        maps_base = maps_base or {}
        maps_growth = {k: maps_end.get(k, 0) - maps_base.get(k, 0) for k in set(maps_base) | set(maps_end)}
        maps_growth = dict(sorted(((k, v) for k, v in maps_growth.items() if v), key=lambda kv: -abs(kv[1])))
        ticks = [b - a for a, b in zip(machine0, machine1)]
        machine = {"busy_percent": 100 * ticks[0] / ticks[2], "steal_percent": 100 * ticks[1] / ticks[2]}
        statuses = lh.diag_statuses(diag.last) if diag.last is not None else []
        node_counts = {s["name"]: s["values"] for s in statuses}
        out = {
            "minutes": args.minutes, "rate_hz": RATE, "node_cpus": sorted(args.node_cpus or []),
            "harness_cpus": sorted(os.sched_getaffinity(0)), "loadavg_start": load_start,
            "loadavg_end": load_end, "node_alive_at_end": alive,
            "commands": {"sent": n_cmd, "answered": len(targets.answered), "lost": lost_cmd,
                         "duplicates": targets.duplicates, "unknown": targets.unknown},
            "tracking": {"samples_sent": sent_poses, "poses_sent": 3 * sent_poses,
                         "model_errors": len(errors.seen), "unmeasured": unmeasured,
                         "duplicates": errors.duplicates, "foreign": foreign_errors},
            "rss": {"baseline_s": rss_base[0], "baseline_kib": rss_base[1], "end_s": rss_end[0],
                    "end_kib": rss_end[1], "growth_kib": growth, "min_kib": min(r for _, r in rss),
                    "max_kib": max(r for _, r in rss), "slope_kib_per_min": slope_kib_per_min(rss, base_t),
                    "samples": rss, "growth_by_mapping_kib": maps_growth},
            "machine_cpu": machine,
            "latency_ms": p, "p99_drift": drift,
            "per_minute": [{"minute": i + 1, "answers": len(v), "p50_ms": bl.percentile(sorted(v), 0.5),
                            "p99_ms": bl.percentile(sorted(v), 0.99), "max_ms": max(v) if v else None,
                            **(minutes[i] if i < len(minutes) else {})}
                           for i, v in enumerate(targets.latency_ms)],
            "node_diagnostics": node_counts,
            "pass": {"zero_lost": ok_lost, "rss_growth": ok_rss, "p99_drift": ok_lat},
        }

        print()
        bl.table([[r["minute"], r["answers"], f"{r['p50_ms']:.3f}", f"{r['p99_ms']:.3f}", f"{r['max_ms']:.1f}",
                   f"{r.get('rss_kib', 0) / 1024:.2f}", f"{r.get('cpu_percent', float('nan')):.2f}",
                   f"{r.get('loadavg', (float('nan'),))[0]:.2f}"] for r in out["per_minute"]],
                 ["minute", "answers", "p50 ms", "p99 ms", "max ms", "RSS MiB", "node CPU %", "load 1m"])
        print()
        verdict = {True: "pass", False: "FAIL"}
        bl.table([
            ["zero lost", f"commands {n_cmd} sent / {len(targets.answered)} answered once / {lost_cmd} lost / "
             f"{targets.duplicates} dup / {targets.unknown} foreign; tracking {sent_poses} samples "
             f"({3 * sent_poses} poses) / {len(errors.seen)} model_errors / {unmeasured} unmeasured / "
             f"{errors.duplicates} dup / {foreign_errors} foreign", "all 0", verdict[ok_lost]],
            ["RSS growth", f"{rss_base[1] / 1024:.2f} MiB at {rss_base[0]:.0f} s -> {rss_end[1] / 1024:.2f} MiB "
             f"at {rss_end[0]:.0f} s: {growth:+d} KiB (slope {out['rss']['slope_kib_per_min']:+.1f} KiB/min, "
             f"{len(rss)} samples)", "< 1024 KiB", verdict[ok_rss]],
            ["p99 drift", f"first minute p50/p99 {p['first']['p50']:.3f}/{p['first']['p99']:.3f} ms, "
             f"last {p['last']['p50']:.3f}/{p['last']['p99']:.3f} ms: {100 * drift:+.1f} %", "<= +20 %",
             verdict[ok_lat]],
        ], ["criterion", "figure", "target", "verdict"])
        print("RSS growth by mapping (KiB): " + (", ".join(f"{k} {v:+d}" for k, v in maps_growth.items()) or "none"))
        print(f"machine during the run: both cores {machine['busy_percent']:.0f} % busy, "
              f"steal {machine['steal_percent']:.2f} %")
        print(f"load average (1/5/15 min) at start {' '.join(f'{x:.2f}' for x in load_start)}, "
              f"at end {' '.join(f'{x:.2f}' for x in load_end)}; node CPUs {out['node_cpus'] or 'all'}, "
              f"harness CPUs {out['harness_cpus']}; node alive at end: {alive}")
        for name, vals in node_counts.items():
            print(f"node diagnostics {name}: {vals}")
        bl.write_json(args.json or workdir / "soak.json", out)
        return 0 if (ok_lost and ok_rss and ok_lat and alive) else 1
    finally:
        h.close()
        rc, _ = node.stop()
        print(f"node exit code {rc}")


if __name__ == "__main__":
    raise SystemExit(main())
