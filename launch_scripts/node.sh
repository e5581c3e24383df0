#!/usr/bin/env bash
# The leg_dh ROS 2 node with a parameter file, inside a loopback-only network namespace
# (launch_scripts/netns.sh): RustDDS announces discovery on every interface otherwise.
#
# usage: launch_scripts/node.sh [PARAMS_FILE] [extra --ros-args arguments...]
#   PARAMS_FILE  default config/default.yaml
#   e.g. launch_scripts/node.sh config/default.yaml -p max_foot_step:=0.05 -r /leg/foot_target:=/target
# ROS_DOMAIN_ID is passed through (default 0). Builds the release binary if it is missing.
# LEG_DH_CPUS=LIST (taskset -c syntax, e.g. 2) pins the node's threads to those CPUs: its
# two busy threads (RustDDS's event loop and the node's) then hand messages over on one
# core, which costs about a quarter less CPU than across cores (BENCHMARKS.md).
# To run other DDS processes beside it, start them in the same namespace
# (netns.sh --name N --create / --exec), never outside one.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
params="${1:-$root/config/default.yaml}"
[ $# -gt 0 ] && shift
[ -f "$params" ] || { echo "node.sh: no parameter file $params" >&2; exit 2; }
bin="$root/target/release/leg_dh"
if [ ! -x "$bin" ]; then
  (cd "$root" && cargo build --release --bin leg_dh)
fi
pin=()
[ -n "${LEG_DH_CPUS:-}" ] && pin=(taskset -c "$LEG_DH_CPUS")
exec "$root/launch_scripts/netns.sh" -- env ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-0}" \
  "${pin[@]}" "$bin" node --ros-args --params-file "$params" "$@"
