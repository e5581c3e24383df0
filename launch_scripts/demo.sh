#!/usr/bin/env bash
# The main job on the embedded default patient (right leg, L4 = 0.453 m, L10 = 0.372 m):
# builds leg_dh, writes the URDF of the default leg, and runs FK over a knee-flexion
# sweep, printing knee and foot positions (mm, model frame W) for each pose.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
cargo build --release --quiet --bin leg_dh
bin="$root/target/release/leg_dh"
mkdir -p out
"$bin" urdf -o out/leg_9dof.urdf
echo "URDF of the default leg: out/leg_9dof.urdf"
echo "knee flexion sweep (hip flexed 30 deg), positions in mm in W (x lateral, y anterior, z superior):"
python3 - "$bin" <<'PY'
import json, math, subprocess, sys
poses = [[0, math.radians(30), 0, 0, math.radians(k), 0, 0, 0, 0, 0] for k in range(0, 121, 20)]
out = subprocess.run([sys.argv[1], "fk"], input="\n".join(" ".join(map(str, p)) for p in poses) + "\n",
                     capture_output=True, text=True, check=True).stdout.splitlines()
print(f"{'flexion':>8} {'knee x':>8} {'knee y':>8} {'knee z':>8} {'foot x':>8} {'foot y':>8} {'foot z':>8}")
for p, line in zip(poses, out):
    r = json.loads(line)
    k, f = r["knee"], r["foot_position"]
    print(f"{math.degrees(p[4]):7.0f}° " + " ".join(f"{1000*v:8.1f}" for v in k + f))
PY
