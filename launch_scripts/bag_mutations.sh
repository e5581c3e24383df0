#!/usr/bin/env bash
# Mutated-bag campaign: N damaged copies (default 500) of each simulated bag variant
# (none/zstd/lz4 chunks, as .mcap and as a rosbag2 directory) through `leg_dh replay`;
# fails on any exit other than 0/1, peak RSS of 200 MB or more, a stall, or an exit 1
# without exactly one error line. Extra arguments go to tests/python/bag_mutations.py
# (--seed, --keep DIR, --json FILE).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
n="${1:-500}"
shift || true
bin="${LEG_DH_BIN:-$root/target/release/leg_dh}"
[ -x "$bin" ] || { echo "no leg_dh binary at $bin: cargo build --release" >&2; exit 2; }
LEG_DH_BIN="$bin" exec .venv/bin/python tests/python/bag_mutations.py --n "$n" "$@"
