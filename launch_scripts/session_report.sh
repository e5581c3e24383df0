#!/usr/bin/env bash
# The paper's validation on the default synthetic cadaver session, in one command:
# simulates 3.58 min at 120 Hz (25,776 samples), replays it, prints the figures.
# Output in out/session/ (bag, its parameter file, errors.csv, summary.json, SVG figures).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
cargo build --release --quiet --bin leg_dh
bin="$root/target/release/leg_dh"
dir=out/session
mkdir -p "$dir"
"$bin" simulate --out "$dir/session.mcap" "$@"
"$bin" replay "$dir/session.mcap" --config "$dir/session.yaml" --out "$dir/report"
python3 - "$dir/report/summary.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
mm = lambda v: f"{1e3 * v:.3f} mm"
e = s["errors"]
print(f"samples {s['samples']}, skipped poses {s['skipped']['total_poses']}")
for k in ("knee_error_norm", "foot_error_norm", "foot_error_coupled_norm"):
    st = e[k]
    print(f"{k:26s} min {mm(st['min'])}  median {mm(st['median'])}  p99 {mm(st['p99'])}  max {mm(st['max'])}")
g = s.get("ground_truth")
if g:
    st = g["foot_error_with_true_sliding"]
    print(f"{'foot error, true sliding':26s} median {mm(st['median'])}  max {mm(st['max'])}  "
          f"within e_max: {g['with_true_sliding_within_e_max']}/{g['matched_samples']}")
u = s["uncertainty"]
print(f"tau1 {mm(u['tau1'])}, tau2 {mm(u['tau2'])}, e_max {mm(u['e_max'])}; within bound {s['within_bound']}/{s['samples']}")
PY
