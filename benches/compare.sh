#!/usr/bin/env bash
# Runs a criterion bench on an earlier commit and on the work tree in one go, sharing one
# target directory, so the second run compares against the first ("before") as its
# criterion baseline on the same machine and load.
#
# usage: benches/compare.sh BASE_COMMIT [BENCH] [criterion args...]   (BENCH: kinematics)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
base=${1:?usage: benches/compare.sh BASE_COMMIT [BENCH] [criterion args...]}
bench=${2:-kinematics}
shift $(( $# >= 2 ? 2 : 1 ))
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$root/target}"
wt=$(mktemp -d /tmp/leg_dh_bench_base.XXXXXX)
cleanup() { git -C "$root" worktree remove --force "$wt" >/dev/null 2>&1 || rm -rf "$wt"; }
trap cleanup EXIT
git -C "$root" worktree add --detach -q "$wt" "$base"
echo "== before: $(git -C "$root" rev-parse --short "$base")"
(cd "$wt" && cargo bench --bench "$bench" -- --save-baseline before "$@")
echo "== after: work tree at $(git -C "$root" rev-parse --short HEAD)$(git -C "$root" diff --quiet || echo ' (modified)')"
(cd "$root" && cargo bench --bench "$bench" -- --baseline before "$@")
