#!/usr/bin/env python3
"""Tracking at 120 Hz and 1 kHz: every paired sample yields a model_error (none lost at 120 Hz).

For each rate: `leg_dh simulate --rate R --duration D` writes a session bag and its params;
`leg_dh replay` counts the paired samples offline (the reference); a fresh node with the
session's params gets the bag from tests/harness/bag_player.py at the recorded pace; the
model_errors are matched by header stamp against the offline rows.

    launch_scripts/netns.sh -- bash -c '. launch_scripts/env.sh && python3 tests/bench/bench_tracking.py'
"""

import argparse
import csv
import json
import os
import subprocess
import sys
import time

import benchlib as bl

lh = bl.lh


def csv_stamp_ns(text):
    sec, _, frac = text.partition(".")
    return int(sec) * 1_000_000_000 + int((frac + "000000000")[:9])


def run_rate(rate, duration, domain, workdir, qos_kind, cpus=None):
    bag = workdir / f"track_{int(rate)}hz.mcap"
    cfg = bag.with_suffix(".yaml")
    subprocess.run([lh.leg_dh_bin(), "simulate", "--out", str(bag), "--duration", str(duration),
                    "--rate", str(rate), "--seed", "5"], check=True, capture_output=True, timeout=600)
    off = workdir / f"track_{int(rate)}hz_replay"
    subprocess.run([lh.leg_dh_bin(), "replay", str(bag), "--config", str(cfg), "--out", str(off), "--no-plots"],
                   check=True, capture_output=True, timeout=600)
    with open(off / "errors.csv", newline="") as f:
        want = {csv_stamp_ns(r["stamp"]) for r in csv.DictReader(f)}
    node = bl.start_node(domain, workdir, params=cfg, name=f"track{int(rate)}", cpus=cpus)
    h = lh.Harness(domain, collect=("model_error",))
    try:
        h.handshake(inputs=("pelvis", "femur", "tibia"), outputs=("model_error",), timeout=20)
        t0 = bl.proc_stat(node.pid)
        w0 = time.monotonic()
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        p = subprocess.run([sys.executable, str(lh.ROOT / "tests" / "harness" / "bag_player.py"), str(bag),
                            "--qos", qos_kind, "--linger", "1.0"],
                           capture_output=True, text=True, env=env, timeout=duration + 120)
        w1 = time.monotonic()
        t1 = bl.proc_stat(node.pid)
        lines = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
        player = json.loads(lines[-1]) if lines else {"error": p.stderr[-500:]}
        h.col["model_error"].wait_count(len(want), 3.0)
        got = [lh.stamp_ns(m.header.stamp) for m in h.col["model_error"].msgs()]
        gs = set(got)
        return {"rate_hz": rate, "duration_s": duration, "offline_paired": len(want), "model_errors": len(got),
                "matched": len(gs & want), "lost": len(want - gs), "extra": len(gs - want),
                "duplicates": len(got) - len(gs), "player": player,
                "node_cpu_percent": 100 * (t1[0] - t0[0]) / (w1 - w0), "node_rss_kib": t1[1],
                "node_hwm_kib": t1[2]}
    finally:
        h.close()
        node.stop()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rates", default="120,1000")
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--qos", choices=("reliable", "sensor"), default="reliable")
    ap.add_argument("--json", default=None)
    bl.add_cpus_argument(ap)
    args = ap.parse_args()
    domain, workdir = bl.setup("bench_tracking")
    out = {"qos": args.qos, "runs": []}
    for k, rate in enumerate(float(r) for r in args.rates.split(",")):
        res = run_rate(rate, args.duration, 1 + (domain + k) % 232, workdir, args.qos, args.node_cpus)
        out["runs"].append(res)
        print(f"{rate:.0f} Hz: {res['matched']}/{res['offline_paired']} matched, lost {res['lost']},"
              f" late p99 {res['player'].get('late_ms', {}).get('p99')} ms", flush=True)
    rows = [[f"{r['rate_hz']:.0f}", r["offline_paired"], r["model_errors"], r["lost"], r["extra"],
             r["player"].get("late_ms", {}).get("p99"), f"{r['node_cpu_percent']:.1f}",
             f"{r['node_rss_kib'] / 1024:.1f}"] for r in out["runs"]]
    print()
    bl.table(rows, ["rate Hz", "paired (offline)", "model_errors", "lost", "extra", "player late p99 ms",
                    "node CPU %", "node RSS MiB"])
    bl.write_json(args.json or workdir / "tracking.json", out)
    r120 = [r for r in out["runs"] if r["rate_hz"] == 120]
    return 0 if all(r["lost"] == 0 for r in r120) else 1


if __name__ == "__main__":
    raise SystemExit(main())
