#!/usr/bin/env bash
# The whole test suite, from a fresh clone: installs what it needs, then runs
# formatting and lint checks, the Rust tests, and the Python oracle tests.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
# One-shot builds on a disk of unknown size: incremental caches only take room, and so does
# debug info (70 MB in each of the ~40 release test binaries). The release builds carry none
# (a panic still names its file and line), the unoptimised ones (patch tests, proptests, the
# ASan fuzz smoke) line tables for readable backtraces.
export CARGO_INCREMENTAL=0
export CARGO_PROFILE_RELEASE_DEBUG=0
export CARGO_PROFILE_DEV_DEBUG=line-tables-only
disk() { echo "   disk: $(df -h --output=avail . | tail -1 | tr -d ' ') free"; }
disk

./launch_scripts/setup.sh

echo "== vendor/rustdds is the published crate plus its listed patches"
vendor/rustdds/verify.sh
echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy --all-targets -- -D warnings"
cargo clippy --all-targets --release -- -D warnings
echo "== cargo build --release"
cargo build --release --bins
echo "== cargo test --release"
cargo test --release --all-targets
echo "== doctests and cargo doc (no warnings)"
cargo test --release --doc
RUSTDOCFLAGS="-D warnings" cargo doc --no-deps --lib
disk
echo "== vendor/rustdds: the unit test of each patch (they make participants: loopback only)"
vendor/rustdds/test_patches.sh
disk
echo "== cargo test (debug, overflow checks on): the parameter schema's and the motion window's proptests"
cargo test --test param_schema --test motion_window
echo "== fuzz smoke: every fuzz target over its committed corpus (cargo-fuzz, nightly)"
./launch_scripts/fuzz.sh --smoke
disk
echo "== python oracle tests (Pinocchio, check_urdf, bag interop)"
LEG_DH_BIN="$root/target/release/leg_dh" .venv/bin/python -m pytest -q tests/python
echo "== ROS 2 (rclpy from PyPI) and leg_msgs into .venv"
./launch_scripts/setup_ros.sh
echo "== node over real DDS: rclpy harness, inside a loopback-only network namespace"
LEG_DH_BIN="$root/target/release/leg_dh" ./launch_scripts/harness.sh -q tests/harness
disk
