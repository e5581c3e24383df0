#!/usr/bin/env bash
# The rclpy harness against the release node, inside one loopback-only namespace:
#   launch_scripts/harness.sh [PYTEST ARGS...]        (default: -q tests/harness)
# Builds nothing: it needs target/release/leg_dh (cargo build --release) and the venv
# (launch_scripts/setup_ros.sh). LEG_DH_BIN overrides the binary. Exits with pytest's code.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
bin="${LEG_DH_BIN:-$root/target/release/leg_dh}"
[ -x "$bin" ] || { echo "harness.sh: no $bin: run cargo build --release" >&2; exit 2; }
[ -d "$root/.venv/leg_msgs_install/share/leg_msgs" ] ||
  { echo "harness.sh: no ROS venv: run launch_scripts/setup_ros.sh" >&2; exit 2; }
[ $# -gt 0 ] || set -- -q tests/harness
export LEG_DH_BIN="$bin"
exec "$root/launch_scripts/netns.sh" -- bash -c '. launch_scripts/env.sh && exec python -m pytest "$@"' harness "$@"
