"""A reader that loses packets in a command flood must get foot targets again.

Under a flood, a Fast DDS reader of /leg/foot_target that loses datagrams can wedge on
the RustDDS writer: it asks for the same repairs every 100 ms and never takes them, the
writer's send window fills, and later writers of the topic do not reach it either while
that writer is still matched. After target_writer_reset_after of a full window the node
deletes the writer and makes a new one in the same participant; the old writer's SEDP
dispose (with the key hash Fast DDS needs, vendor/rustdds/PATCHES.md) unmatches it.
The harness side runs in its own process
(lossy_flood.py) with a small socket receive buffer (fastdds_lossy_profile.xml), which
makes the wedge happen in nearly every run rather than in about one in ten.
"""

import json
import os
import subprocess
import sys

import legdh_harness as lh

HERE = os.path.dirname(os.path.abspath(__file__))
RESET_AFTER = 2.0
FLOOD = 8.0
WAIT = 15.0


def test_a_reader_wedged_in_a_flood_gets_targets_again(node_factory, domain_id, tmp_path):
    node = node_factory(lh.write_params(tmp_path / "wedge.yaml",
                                        f"    target_writer_reset_after: {RESET_AFTER}\n"))
    node.wait_up()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
               FASTDDS_DEFAULT_PROFILES_FILE=os.path.join(HERE, "fastdds_lossy_profile.xml"))
    run = subprocess.run([sys.executable, os.path.join(HERE, "lossy_flood.py"), str(FLOOD), str(WAIT)],
                         capture_output=True, text=True, env=env, timeout=FLOOD + WAIT + 40)
    lines = [ln for ln in run.stdout.splitlines() if ln.startswith("{")]
    assert run.returncode == 0 and lines, f"rc {run.returncode}\n{run.stdout}\n{run.stderr[-3000:]}"
    r = json.loads(lines[-1])
    print(f"\n{r}; node log: {node.stderr_text().count('replaced the writer')} writer resets")
    assert r["answered_after"] is not None, \
        f"no foot target within {2 + WAIT:.0f} s of the flood's end: {r}\n{node.logs()}"
    # Each replaced writer was unmatched by its dispose: only the current one is seen.
    assert r["publishers"] == 1, r
