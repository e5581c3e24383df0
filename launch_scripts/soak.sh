#!/usr/bin/env bash
# Soak benchmark: the release node for MINUTES (default 10) with commands and tracking
# both at 120 Hz (benches/soak.py), inside one loopback-only namespace:
#   launch_scripts/soak.sh [MINUTES] [soak.py ARGS...]
# Builds nothing: it needs target/release/leg_dh (cargo build --release) and the venv
# (launch_scripts/setup_ros.sh). LEG_DH_BIN overrides the binary. With 2 or more CPUs the
# harness runs on CPU 0 and the node on CPU 1 (SOAK_PIN=0: both float), so neither takes
# the other's core. Figures and the JSON go to out/bench (LEGDH_BENCH_DIR overrides).
# Exits with soak.py's code: 1 if a criterion failed.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
minutes="${1:-10}"
[ $# -gt 0 ] && shift
[[ "$minutes" =~ ^[1-9][0-9]*$ ]] || { echo "soak.sh: MINUTES must be a whole number >= 1, not '$minutes'" >&2; exit 2; }
bin="${LEG_DH_BIN:-$root/target/release/leg_dh}"
[ -x "$bin" ] || { echo "soak.sh: no $bin: run cargo build --release" >&2; exit 2; }
[ -d "$root/.venv/leg_msgs_install/share/leg_msgs" ] ||
  { echo "soak.sh: no ROS venv: run launch_scripts/setup_ros.sh" >&2; exit 2; }
export LEG_DH_BIN="$bin"
pin=() node_cpus=()
if [ "${SOAK_PIN:-1}" != 0 ] && [ "$(nproc)" -ge 2 ]; then
  pin=(taskset -c 0)
  node_cpus=(--node-cpus 1)
fi
echo "soak.sh: $(date -u '+%F %T') UTC, commit $(git rev-parse --short HEAD 2>/dev/null || echo '?'), $minutes min, load $(cut -d' ' -f1-3 /proc/loadavg)"
exec "$root/launch_scripts/netns.sh" -- "${pin[@]}" bash -c \
  '. launch_scripts/env.sh && exec python3 benches/soak.py --minutes "$@"' soak "$minutes" "${node_cpus[@]}" "$@"
