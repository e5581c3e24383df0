#!/usr/bin/env python3
"""The table of benches/node_compare.sh: old and new side by side, each pass, and new/old.

    python3 benches/node_compare.py DIR    (DIR: the JSON files node_compare.sh wrote)
"""

import json
import statistics
import sys
from collections import defaultdict
from pathlib import Path


def load(d):
    runs = defaultdict(list)  # (label, kind) -> [json, ...] in pass order
    for f in sorted(Path(d).glob("*.json"), key=lambda p: int(p.stem.split(".")[-1])):
        label, kind, _ = f.stem.split(".")
        runs[(label, kind)].append(json.loads(f.read_text()))
    return runs


def dds_threads(rows):
    """CPU % of the RustDDS threads, and of the rest (the node's own and tokio's)."""
    dds = sum(t["cpu_percent"] for t in rows if t["thread"].startswith("RustDDS"))
    return dds, sum(t["cpu_percent"] for t in rows) - dds


def figures(runs, label):
    f = defaultdict(list)
    for load in ("both", "tracking"):
        for r in runs.get((label, f"res_{load}"), []):
            f[f"node CPU, {load}, % of a core"].append(r["leg_dh"]["load_cpu_percent"])
            dds, rest = dds_threads(r["leg_dh_threads"])
            f[f"  RustDDS threads, {load}"].append(dds)
            f[f"  other threads, {load}"].append(rest)
            if load == "both":
                dds, rest = dds_threads(r["leg_dh_idle_threads"])
                f["node CPU, idle, % of a core"].append(dds + rest)
                f["  RustDDS threads, idle"].append(dds)
                f["  other threads, idle"].append(rest)
                f["RSS at the end, MiB (both streams)"].append(r["leg_dh"]["rss_mib"])
                f["peak RSS, MiB (both streams)"].append(r["leg_dh"]["hwm_mib"])
                f["foot targets / commands"].append(f"{r['foot_targets']}/{r['commands']}")
    for r in runs.get((label, "lat"), []):
        node, echo = r["impl"]["leg_dh"]["callback"], r["impl"]["rclpy_echo"]["callback"]
        f["round trip median, ms"].append(node["median_ms"])
        f["round trip p99, ms"].append(node["p99_ms"])
        f["rclpy echo median, ms (same run)"].append(echo["median_ms"])
        f["median / rclpy echo median"].append(node["median_ms"] / echo["median_ms"])
        f["lost / sent"].append(f"{r['impl']['leg_dh']['lost']}/{r['impl']['leg_dh']['sent']}")
    return f


def cell(v):
    return ", ".join(x if isinstance(x, str) else f"{x:.3g}" if abs(x) < 10 else f"{x:.1f}" for x in v)


def main():
    runs = load(sys.argv[1])
    old, new = figures(runs, "old"), figures(runs, "new")
    print("| figure | old | new | new / old (means) |")
    print("|---|---|---|---|")
    for k in new:
        o, n = old.get(k, []), new[k]
        ratio = ""
        if o and n and not isinstance(n[0], str) and statistics.mean(o) != 0:
            ratio = f"{statistics.mean(n) / statistics.mean(o):.2f}"
        print(f"| {k} | {cell(o)} | {cell(n)} | {ratio} |")


if __name__ == "__main__":
    main()
