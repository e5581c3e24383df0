"""Mutated-bag campaign: `leg_dh replay` on damaged copies of simulated bags.

For each chunk compression (none as `leg_dh simulate` writes it; zstd and lz4 rewritten by
the `mcap` Python writer, small chunks so a file holds several) and each container (a
`.mcap` file, a rosbag2 directory holding it), N mutations are replayed: a random bit
flipped anywhere, a random bit flipped inside the summary section (footer included), the
file truncated at a random offset, and for directories a byte of `metadata.yaml` changed.

A run passes when it exits 0 or 1 within the timeout, its peak RSS (from wait4) stays
under the limit, and an exit 1 prints exactly one `Error:` report (anyhow's: the
context line, then its causes; the first cause is the reader's own message, which is
what is collected). Failures are
kept as files for regression tests.

    .venv/bin/python tests/python/bag_mutations.py --n 500 [--seed 1] [--keep DIR]
"""

import argparse
import collections
import json
import os
import random
import re
import resource
import shutil
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

RSS_LIMIT_KB = 200 * 1024
TIMEOUT_S = 30.0
COMPRESSIONS = ["none", "zstd", "lz4"]
CONTAINERS = ["mcap", "rosbag2"]


def simulate(binary, out):
    """A 0.2 s simulated session (a few KB) and its parameter file."""
    subprocess.run([binary, "simulate", "--out", str(out), "--duration", "0.2", "--rate", "30"],
                   check=True, capture_output=True, timeout=60)
    return out.with_suffix(".yaml")


def rechunk(src, dst, compression):
    """Rewrites `src` with `compression` chunks of about 4 KiB (CRCs on, as mcap's C++ writer)."""
    kind = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}[compression]
    with open(src, "rb") as f, open(dst, "wb") as o:
        reader = make_reader(f)
        summary = reader.get_summary()
        writer = Writer(o, compression=kind, chunk_size=4096, enable_data_crcs=True)
        writer.start(profile=reader.get_header().profile, library="bag_mutations")
        schemas = {s.id: writer.register_schema(s.name, s.encoding, s.data)
                   for s in summary.schemas.values()}
        channels = {c.id: writer.register_channel(c.topic, c.message_encoding,
                                                  schemas.get(c.schema_id, 0), c.metadata)
                    for c in summary.channels.values()}
        for _schema, channel, m in reader.iter_messages(log_time_order=False):
            writer.add_message(channels[channel.id], m.log_time, m.data, m.publish_time, m.sequence)
        writer.finish()


METADATA = """rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 200000000
  starting_time:
    nanoseconds_since_epoch: 0
  message_count: 0
  topics_with_message_count: []
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - bag_0.mcap
  files:
    - path: bag_0.mcap
      starting_time:
        nanoseconds_since_epoch: 0
      duration:
        nanoseconds: 200000000
      message_count: 0
  custom_data: ~
  ros_distro: kilted
"""


def summary_start(data):
    """Where the summary section starts (the footer's summary_start, or the footer itself)."""
    footer = len(data) - 8 - 29
    start = struct.unpack_from("<Q", data, footer + 9)[0]
    return start if 0 < start <= footer else footer


def mutate(data, kind, rng):
    """The mutated bytes and a short description."""
    b = bytearray(data)
    if kind == "flip":
        i = rng.randrange(len(b))
    elif kind == "summary_flip":
        i = rng.randrange(summary_start(data), len(b))
    elif kind == "truncate":
        cut = rng.randrange(len(b))
        return bytes(b[:cut]), f"cut at {cut}"
    else:
        raise ValueError(kind)
    bit = rng.randrange(8)
    b[i] ^= 1 << bit
    return bytes(b), f"bit {bit} of byte {i}"


def run(binary, bag, config, out_dir):
    """(exit code, peak RSS in KiB, stderr) of one replay; "timeout" if it stalls."""
    with tempfile.TemporaryFile() as err:
        def limit():
            # A safety net for the machine: an allocation past 2 GiB fails (an abort, which
            # is a finding) instead of swapping.
            resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))

        proc = subprocess.Popen(
            [binary, "replay", str(bag), "--config", str(config), "--out", str(out_dir), "--no-plots"],
            stdout=subprocess.DEVNULL, stderr=err, preexec_fn=limit,
            env={**os.environ, "RUST_BACKTRACE": "0", "NO_COLOR": "1"})
        deadline = time.monotonic() + TIMEOUT_S
        timed_out = False
        while True:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            if time.monotonic() > deadline:
                timed_out = True
                proc.kill()
                _, status, usage = os.wait4(proc.pid, 0)
                break
            time.sleep(0.002)
        proc.returncode = 0  # reaped above; keep Popen from waiting again
        code = "timeout" if timed_out else os.waitstatus_to_exitcode(status)
        err.seek(0)
        return code, usage.ru_maxrss, err.read().decode(errors="replace")


def normalise(line, names):
    """An error line with paths and numbers replaced, so equal causes group together."""
    for name in names:
        line = line.replace(name, "<bag>")
    return re.sub(r"\b[0-9A-Fa-f]*\d[0-9A-Fa-f]*\b", "N", line.strip())


def campaign(binary, n, seed, work, keep=None):
    """Runs the campaign; returns per-variant results (see `report`)."""
    work = Path(work)
    rng = random.Random(seed)
    base = work / "base.mcap"
    config = simulate(binary, base)
    sources = {"none": base}
    for c in ("zstd", "lz4"):
        sources[c] = work / f"base_{c}.mcap"
        rechunk(base, sources[c], c)
    results = {}
    for compression in COMPRESSIONS:
        data = sources[compression].read_bytes()
        for container in CONTAINERS:
            variant = f"{compression}/{container}"
            kinds = ["flip", "summary_flip", "truncate"] + (["metadata"] if container == "rosbag2" else [])
            r = {"runs": 0, "exit_codes": collections.Counter(), "max_rss_kb": 0, "errors": collections.Counter(),
                 "failures": [], "bytes": len(data)}
            t0 = time.monotonic()
            for i in range(n):
                kind = kinds[i % len(kinds)]
                case = work / f"case_{container}"
                shutil.rmtree(case, ignore_errors=True)
                if container == "mcap":
                    case.mkdir()
                    bag = case / "bag.mcap"
                    mcap_path = bag
                else:
                    case.mkdir()
                    bag = case
                    mcap_path = case / "bag_0.mcap"
                    meta = METADATA.encode()
                    if kind == "metadata":
                        m = bytearray(meta)
                        m[rng.randrange(len(m))] = rng.randrange(256)
                        meta = bytes(m)
                    (case / "metadata.yaml").write_bytes(meta)
                if kind == "metadata":
                    mutated, what = data, "metadata.yaml byte"
                else:
                    mutated, what = mutate(data, kind, rng)
                mcap_path.write_bytes(mutated)
                code, rss, stderr = run(binary, bag, config, work / "out")
                r["runs"] += 1
                r["exit_codes"][code] += 1
                r["max_rss_kb"] = max(r["max_rss_kb"], rss)
                lines = [l for l in stderr.splitlines() if l.strip()]
                error_lines = [l for l in lines if l.startswith("Error:")]
                problem = None
                if code not in (0, 1):
                    problem = f"exit {code}"
                elif rss >= RSS_LIMIT_KB:
                    problem = f"peak RSS {rss} KiB"
                elif code == 1 and len(error_lines) != 1:
                    problem = f"{len(error_lines)} error lines"
                if code == 1 and error_lines:
                    # One line: the command's context and the reader's causes, joined by ": ".
                    first = error_lines[0][len("Error:"):].strip()
                    r["errors"][normalise(first, [str(bag), str(mcap_path), str(case)])] += 1
                if problem:
                    r["failures"].append({"kind": kind, "what": what, "problem": problem,
                                          "stderr": stderr[-2000:]})
                    if keep:
                        dst = Path(keep) / f"{compression}_{container}_{i}"
                        shutil.copytree(case, dst, dirs_exist_ok=True)
            r["seconds"] = time.monotonic() - t0
            results[variant] = r
    return results


def report(results, command):
    """The `## Bags` section's campaign table as Markdown."""
    out = [f"Command: `{command}`", "",
           "| bag | runs | exit 0 | exit 1 | other | max RSS (MiB) | time (s) |",
           "|---|---|---|---|---|---|---|"]
    errors = collections.Counter()
    for variant, r in results.items():
        codes = r["exit_codes"]
        other = sum(v for k, v in codes.items() if k not in (0, 1))
        out.append(f"| {variant} ({r['bytes']} B) | {r['runs']} | {codes.get(0, 0)} | {codes.get(1, 0)} | "
                   f"{other} | {r['max_rss_kb'] / 1024:.1f} | {r['seconds']:.1f} |")
        errors.update(r["errors"])
    out += ["", "Distinct error lines (paths as `<bag>`, numbers as `N`), all variants:", "",
            "| count | error |", "|---|---|"]
    for line, count in errors.most_common():
        out.append(f"| {count} | `{line.replace('|', '/')}` |")
    return "\n".join(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=500, help="mutations per bag variant")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--bin", default=os.environ.get("LEG_DH_BIN", "target/release/leg_dh"))
    ap.add_argument("--keep", help="copy failing inputs into this directory")
    ap.add_argument("--json", help="write the raw results here")
    args = ap.parse_args()
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="bag_mutations_") as work:
        results = campaign(args.bin, args.n, args.seed, work, args.keep)
    command = f"launch_scripts/bag_mutations.sh {args.n}" + (f" --seed {args.seed}" if args.seed != 1 else "")
    print(report(results, command))
    print(f"\nTotal {time.monotonic() - t0:.0f} s")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1, default=dict))
    failures = [(v, f) for v, r in results.items() for f in r["failures"]]
    for variant, f in failures[:20]:
        print(f"FAIL {variant} {f['kind']} {f['what']}: {f['problem']}\n{f['stderr']}", file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
