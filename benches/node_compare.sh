#!/usr/bin/env bash
# The node beside an earlier build, in one run on one machine: CPU (both 120 Hz streams,
# tracking alone, idle; by thread), RSS, and the round trip against the rclpy echo, for
# the two binaries in alternating order, then one table (benches/node_compare.py).
#
#   usage: benches/node_compare.sh OLD_BIN NEW_BIN [PASSES] [SECONDS]
# OLD_BIN is e.g. a worktree build of an earlier commit:
#   git worktree add /tmp/base COMMIT && (cd /tmp/base && cargo build --release --bin leg_dh)
# Every process runs inside one loopback-only namespace (launch_scripts/netns.sh).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
old=${1:?usage: benches/node_compare.sh OLD_BIN NEW_BIN [PASSES] [SECONDS]}
new=${2:?usage: benches/node_compare.sh OLD_BIN NEW_BIN [PASSES] [SECONDS]}
passes=${3:-2}
seconds=${4:-20}
out=$(mktemp -d /tmp/leg_dh_node_compare.XXXXXX)
cd "$root"
run() { # BIN LABEL PASS
  local bin=$1 label=$2 pass=$3
  for load in both tracking; do
    LEG_DH_BIN="$bin" LEGDH_BENCH_DIR="$out/work" launch_scripts/netns.sh -- bash -c \
      '. launch_scripts/env.sh && python3 tests/bench/bench_resources.py --load "$1" --seconds "$2" --json "$3"' \
      res "$load" "$seconds" "$out/$label.res_$load.$pass.json" > "$out/$label.res_$load.$pass.log"
  done
  LEG_DH_BIN="$bin" LEGDH_BENCH_DIR="$out/work" launch_scripts/netns.sh -- bash -c \
    '. launch_scripts/env.sh && python3 tests/bench/bench_latency.py --json "$1"' \
    lat "$out/$label.lat.$pass.json" > "$out/$label.lat.$pass.log"
}
for p in $(seq "$passes"); do
  if [ $((p % 2)) -eq 1 ]; then run "$old" old "$p"; run "$new" new "$p"
  else run "$new" new "$p"; run "$old" old "$p"; fi
done
python3 benches/node_compare.py "$out"
echo "raw results in $out"
