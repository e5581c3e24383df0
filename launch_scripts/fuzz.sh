#!/usr/bin/env bash
# Fuzzes every way bytes enter leg_dh (the targets of fuzz/fuzz_targets/, see
# docs/fuzzing.md) with cargo-fuzz (libFuzzer) on the nightly toolchain, one target at a
# time, each starting from its committed seed corpus fuzz/corpus/TARGET/.
#
# usage: launch_scripts/fuzz.sh [--keep-going] [SECONDS_PER_TARGET] [TARGET...]
#                                            (default: 60 s per target, all targets)
#        launch_scripts/fuzz.sh --smoke [TARGET...]   each target over its corpus once
#        launch_scripts/fuzz.sh --merge [TARGET...]   grown inputs into the corpus
#
# New inputs go to fuzz/work/corpus/TARGET/ (not committed; --merge adds to
# fuzz/corpus/TARGET/ only those that reach new coverage, libFuzzer's -merge=1, what
# `cargo fuzz cmin` runs), logs to fuzz/work/logs/, and a crashing, out-of-memory or
# timed-out input to fuzz/artifacts/TARGET/. A run stops at its target's first finding
# unless --keep-going (libFuzzer's fork mode, which goes on and counts them). Exits
# non-zero if any target found one. Installs cargo-fuzz (pinned) if it is missing; needs
# a nightly toolchain.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root/fuzz"

CARGO_FUZZ_VERSION=0.13.1
ALL=(node_inputs param_gate bag_read config_yaml params_file ros_args fk_lines)

smoke=0
merge=0
keep_going=0
seconds=60
if [[ "${1:-}" == "--keep-going" ]]; then
  keep_going=1
  shift
fi
if [[ "${1:-}" == "--smoke" ]]; then
  smoke=1
  shift
elif [[ "${1:-}" == "--merge" ]]; then
  merge=1
  shift
elif [[ "${1:-}" =~ ^[0-9]+$ ]]; then
  seconds=$1
  shift
elif [[ "${1:-}" == -h || "${1:-}" == --help ]]; then
  sed -n '2,18p' "$0"
  exit 0
fi
targets=("$@")
[[ ${#targets[@]} -gt 0 ]] || targets=("${ALL[@]}")

# Largest input per target: a bag needs room for chunks, the rest is text or a few
# messages.
max_len() {
  case "$1" in
    bag_read) echo 262144 ;;
    node_inputs | config_yaml | params_file) echo 65536 ;;
    param_gate | fk_lines) echo 16384 ;;
    ros_args) echo 4096 ;;
    *) echo 65536 ;;
  esac
}

if ! rustup toolchain list | grep -q '^nightly'; then
  echo "fuzz: no nightly toolchain (rustup toolchain install nightly); cargo-fuzz needs one" >&2
  exit 2
fi
if [[ "$(cargo fuzz --version 2>/dev/null || true)" != "cargo-fuzz $CARGO_FUZZ_VERSION" ]]; then
  echo "== installing cargo-fuzz $CARGO_FUZZ_VERSION"
  cargo install cargo-fuzz --version "$CARGO_FUZZ_VERSION" --locked
fi

# The smoke run executes each corpus input once: an unoptimised build (debug assertions,
# AddressSanitizer) compiles with 40 % of the release build's CPU time, and the corpus
# still runs in about a minute.
build=()
[[ $smoke == 1 ]] && build=(--dev)
echo "== cargo +nightly fuzz build ${build[*]:-(release)} (debug assertions, AddressSanitizer)"
start=$(date +%s)
cargo +nightly fuzz build "${build[@]}"
echo "   built in $(($(date +%s) - start)) s"

# Leftover per-process scratch directories of bag_read runs that are gone.
for d in /dev/shm/leg_dh_fuzz_*_[0-9]*; do
  [[ -d "$d" ]] || continue
  kill -0 "${d##*_}" 2>/dev/null || rm -rf "$d"
done

mkdir -p work/logs
failed=()
summary=()
for t in "${targets[@]}"; do
  [[ -d "corpus/$t" ]] || { echo "fuzz: no corpus/$t" >&2; exit 2; }
  mkdir -p "work/corpus/$t" "artifacts/$t"
  log="work/logs/$t.log"
  opts=(-max_len="$(max_len "$t")" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1
    -artifact_prefix="$root/fuzz/artifacts/$t/")
  if [[ $merge == 1 ]]; then
    echo "== merge $t: work/corpus/$t into corpus/$t (new coverage only)"
    before=$(ls "corpus/$t" | wc -l)
    cargo +nightly fuzz run "$t" "$root/fuzz/corpus/$t" "$root/fuzz/work/corpus/$t" -- \
      -merge=1 -max_len="$(max_len "$t")" -timeout=10 -rss_limit_mb=2048 >"$log" 2>&1 || {
      echo "fuzz: merge of $t failed, see fuzz/work/logs/$t.log" >&2
      exit 1
    }
    echo "   corpus/$t: $before -> $(ls "corpus/$t" | wc -l) files, $(du -sh "corpus/$t" | cut -f1)"
    continue
  fi
  if [[ $smoke == 1 ]]; then
    echo "== smoke $t: every corpus input once"
    opts+=(-runs=0)
    dirs=("$root/fuzz/corpus/$t")
  else
    echo "== fuzz $t for ${seconds} s"
    opts+=(-max_total_time="$seconds")
    if [[ $keep_going == 1 ]]; then
      opts+=(-fork=1 -ignore_crashes=1 -ignore_ooms=1 -ignore_timeouts=1)
    fi
    dirs=("$root/fuzz/work/corpus/$t" "$root/fuzz/corpus/$t")
  fi
  rc=0
  cargo +nightly fuzz run "${build[@]}" "$t" "${dirs[@]}" -- "${opts[@]}" >"$log" 2>&1 || rc=$?
  # libFuzzer's last status line (#N ... cov: C ft: F corp: ...) and its final stats.
  # (fork mode: "#N: cov: C ft: F corp: K exec/s: E oom/timeout/crash: o/t/c time: Ts").
  status=$(grep -E '^#[0-9]+' "$log" | tail -1 || true)
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
  rss=$(sed -n 's/^stat::peak_rss_mb: *//p' "$log" | tail -1)
  if [[ -z "$execs" && "$status" =~ ^#([0-9]+): ]]; then
    execs=${BASH_REMATCH[1]}
    # Fork mode's exec/s is the last job's; the run's own is executions over its time.
    secs=$(grep -oE 'time: [0-9]+s' <<<"$status" | grep -oE '[0-9]+' || true)
    [[ -n "$secs" && "$secs" != 0 ]] && rate=$((execs / secs))
  fi
  cov=$(grep -oE 'cov: [0-9]+ ft: [0-9]+' <<<"$status" | tail -1 || true)
  corp=$(grep -oE 'corp: [0-9]+(/[0-9]+[a-zA-Z]*)?' <<<"$status" | tail -1 || true)
  line="$t: ${execs:-?} execs, ${rate:-?} exec/s, ${cov:-cov: ?}, ${corp:-corp: ?}, peak ${rss:-?} MB"
  ignored=$(grep -oE 'oom/timeout/crash: [0-9]+/[0-9]+/[0-9]+' <<<"$status" || true)
  if [[ -n "$ignored" && "$ignored" != "oom/timeout/crash: 0/0/0" ]]; then
    line="$line; FOUND $ignored (inputs in fuzz/artifacts/$t/)"
    failed+=("$t")
  fi
  if [[ $rc != 0 ]]; then
    found=$(grep -oE 'Test unit written to [^ ]+' "$log" | tail -1 | sed 's/Test unit written to //' || true)
    kind=$(grep -oE 'ERROR: (libFuzzer|AddressSanitizer): [a-z-]+|deadly signal|panicked at [^ ]+' "$log" | head -1 || true)
    line="$line; FAILED (exit $rc: ${kind:-see $log}) ${found:+input $found}"
    failed+=("$t")
  fi
  echo "   $line"
  summary+=("$line")
done

echo "== fuzz summary"
printf '   %s\n' "${summary[@]}"
if [[ ${#failed[@]} -gt 0 ]]; then
  echo "fuzz: findings in ${failed[*]} (logs in fuzz/work/logs/, inputs in fuzz/artifacts/)" >&2
  exit 1
fi
