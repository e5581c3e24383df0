#!/usr/bin/env bash
# The main job on the embedded default patient: the node (built-in default patient,
# right leg, L4 0.453 m, L10 0.372 m, with the synthetic session's calibration) fed by a
# synthetic tracking session played in real time, printing a live summary of the
# model-versus-measured error every second. Everything DDS runs inside its own
# loopback-only network namespace, so simulated foot targets never reach a real network.
#   DEMO_DURATION=S (default 30) seconds of session; ROS_DOMAIN_ID (default 42).
# Installs what it needs on a fresh machine (the first run takes a few minutes).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
echo "demo: building leg_dh and setting up the ROS 2 environment (quiet when done)"
cargo build --release --quiet --bin leg_dh
./launch_scripts/setup.sh >/dev/null
./launch_scripts/setup_ros.sh >/dev/null
bin="$root/target/release/leg_dh"
dir=out/demo
mkdir -p "$dir"
"$bin" simulate --out "$dir/session.mcap" --duration "${DEMO_DURATION:-30}"
export LEG_DH_BIN="$bin" DEMO_DIR="$dir" ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
exec ./launch_scripts/netns.sh -- bash -c '
  set -u
  . launch_scripts/env.sh
  "$LEG_DH_BIN" node --ros-args --params-file "$DEMO_DIR/session.yaml" 2>"$DEMO_DIR/node.log" &
  node=$!
  python3 tests/harness/bag_player.py "$DEMO_DIR/session.mcap" >"$DEMO_DIR/player.json" &
  player=$!
  trap "kill $player 2>/dev/null; kill -INT $node 2>/dev/null; wait $node 2>/dev/null" EXIT
  python3 launch_scripts/demo_summary.py --until-pid "$player"
  rc=$?
  wait "$player" || rc=1
  echo "player: $(cat "$DEMO_DIR/player.json")"
  exit $rc
'
