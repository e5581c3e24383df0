"""ROS 2 harness checks: leg_msgs for rclpy, the Fast DDS profile, netns.sh, a DDS smoke test.

Needs launch_scripts/setup_ros.sh to have run, and root (ip netns). Run:

    .venv/bin/python -m pytest tests/harness

Every process that speaks DDS runs inside a fresh loopback-only namespace made by
launch_scripts/netns.sh; each test checks that the namespace is gone afterwards, and kills
by pid whatever it started if something hangs.
"""

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
NETNS = ROOT / "launch_scripts" / "netns.sh"
ENV_SH = ROOT / "launch_scripts" / "env.sh"
HARNESS = Path(__file__).resolve().parent
PROFILE = HARNESS / "fastdds_profile.xml"
VENV = ROOT / ".venv"

JOINTS = [
    "body_align", "hip_flexion", "hip_adduction", "hip_rotation", "knee_flexion",
    "knee_sliding", "knee_varus", "knee_medial", "knee_gap", "knee_rotation",
]

_seq = [0]


def ns_name():
    _seq[0] += 1
    return f"legdh_t{os.getpid()}_{_seq[0]}"


def namespaces():
    out = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True, check=True).stdout
    return {line.split()[0] for line in out.splitlines() if line.strip()}


def alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie is dead for our purposes.
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def cmdline(pid):
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return f.read().decode().split("\0")[:-1]
    except OSError:
        return []


def stop(p, grace=10):
    """Ends a Popen we started, by pid: TERM, then KILL."""
    if p.poll() is None:
        p.terminate()
        try:
            p.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=10)


def _default_sigint():
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def netns_run(shell_cmd, timeout=90, name=None, with_env=True, extra_env=None):
    """Runs `bash -c shell_cmd` (after `. env.sh`) via netns.sh in a new namespace.

    Returns (returncode, stdout, stderr, name); asserts netns.sh removed the namespace.
    """
    name = name or ns_name()
    script = f'. "{ENV_SH}" && {shell_cmd}' if with_env else shell_cmd
    env = dict(os.environ, **(extra_env or {}))
    p = subprocess.Popen([str(NETNS), "--name", name, "--", "bash", "-c", script],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         cwd=ROOT, env=env, preexec_fn=_default_sigint)
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        stop(p)
        out, err = p.communicate()
        pytest.fail(f"timed out after {timeout} s: {shell_cmd}\nstdout:\n{out}\nstderr:\n{err}")
    finally:
        stop(p)
        leaked = name in namespaces()
        subprocess.run([str(NETNS), "--name", name, "--delete"], capture_output=True)
    assert not leaked, f"netns.sh left namespace {name} behind"
    return p.returncode, out, err, name


@pytest.fixture(scope="module", autouse=True)
def ros_env_ready():
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root")
    if not (VENV / "leg_msgs_install" / "share" / "leg_msgs").is_dir():
        pytest.fail("ROS environment missing: run launch_scripts/setup_ros.sh")
    before = {n for n in namespaces() if n.startswith(f"legdh_t{os.getpid()}_")}
    yield
    after = {n for n in namespaces() if n.startswith(f"legdh_t{os.getpid()}_")}
    assert after <= before, f"namespaces left behind: {sorted(after - before)}"


# --- messages ------------------------------------------------------------------------------

def test_leg_msgs_fields_in_canonical_order():
    code = (
        "import json; from leg_msgs.msg import LegJointAngles, ModelError;"
        "print(json.dumps([list(LegJointAngles.get_fields_and_field_types().items()),"
        " list(ModelError.get_fields_and_field_types().items())]))"
    )
    r = subprocess.run(["bash", "-c", f'. "{ENV_SH}" && exec python3 -c "$0"', code],
                       capture_output=True, text=True, timeout=60, check=True)
    angles, error = json.loads(r.stdout.splitlines()[-1])
    assert angles == [["header", "std_msgs/Header"]] + [[j, "double"] for j in JOINTS] + [
        ["procedure", "string"]]
    assert error == [
        ["header", "std_msgs/Header"],
        ["knee_measured", "geometry_msgs/Point"], ["knee_model", "geometry_msgs/Point"],
        ["foot_measured", "geometry_msgs/Point"], ["foot_model", "geometry_msgs/Point"],
        ["knee_error", "geometry_msgs/Vector3"], ["foot_error", "geometry_msgs/Vector3"],
        ["foot_error_coupled", "geometry_msgs/Vector3"],
        ["knee_error_norm", "double"], ["foot_error_norm", "double"],
        ["foot_error_coupled_norm", "double"], ["uncertainty_bound", "double"],
        ["within_bound", "boolean"],
        ["measured_angles", "leg_msgs/LegJointAngles"],
        ["out_of_limits", "sequence<string>"],
    ]


def test_env_sh_is_silent_and_works_from_any_directory(tmp_path):
    r = subprocess.run(
        ["bash", "-c", f'. "{ENV_SH}" && . "{ENV_SH}" && '
         'echo "$RMW_IMPLEMENTATION|$FASTDDS_DEFAULT_PROFILES_FILE|$AMENT_PREFIX_PATH|$(command -v python3)"'],
        capture_output=True, text=True, cwd=tmp_path, timeout=30, check=True)
    assert r.stderr == ""
    rmw, profile, ament, python = r.stdout.strip().split("|")
    assert rmw == "rmw_fastrtps_cpp"
    assert Path(profile) == PROFILE
    assert ament.split(":")[:2] == [str(VENV / "leg_msgs_install"), str(VENV)]  # once each
    assert Path(python).parent == VENV / "bin"


# --- netns.sh ------------------------------------------------------------------------------

def test_namespace_has_only_loopback_with_multicast_route():
    rc, out, err, _ = netns_run(
        "python3 -c 'import socket; print(sorted(n for _, n in socket.if_nameindex()))';"
        " ip -o link show lo; ip route show", with_env=False)
    assert rc == 0, err
    lines = out.splitlines()
    assert lines[0] == "['lo']"
    assert "MULTICAST" in lines[1] and "UP" in lines[1]
    assert "224.0.0.0/4 dev lo" in out


def test_netns_propagates_exit_code():
    rc, _, _, _ = netns_run("exit 7", with_env=False)
    assert rc == 7


@pytest.mark.parametrize("sig,code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_netns_signal_stops_command_and_removes_namespace(sig, code):
    name = ns_name()
    p = subprocess.Popen([str(NETNS), "--name", name, "--", "sleep", "120"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=_default_sigint)
    try:
        pids = []
        deadline = time.monotonic() + 10
        while not pids and time.monotonic() < deadline:
            time.sleep(0.05)
            r = subprocess.run(["ip", "netns", "pids", name], capture_output=True, text=True)
            pids = [int(x) for x in r.stdout.split() if cmdline(int(x)) == ["sleep", "120"]]
        assert pids, "the command never started in the namespace"
        p.send_signal(sig)
        p.wait(timeout=15)
        assert p.returncode == code
        assert name not in namespaces()
        assert not any(alive(pid) for pid in pids), "the command outlived netns.sh"
    finally:
        stop(p)
        subprocess.run([str(NETNS), "--name", name, "--delete"], capture_output=True)


MCAST_RECV = r"""
import socket, struct, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
s.bind(("", 7400))
s.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP,
             struct.pack("4s4s", socket.inet_aton("239.255.0.1"), socket.inet_aton("127.0.0.1")))
s.settimeout(20)
print("ready", flush=True)
print(s.recv(100).decode(), flush=True)
"""
MCAST_SEND = r"""
import socket
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
s.sendto(b"hello-spdp", ("239.255.0.1", 7400))
"""


def test_create_exec_delete_share_one_namespace_and_multicast_on_lo():
    """Two processes in one named namespace: SPDP-style multicast (239.255.0.1:7400) via lo."""
    name = ns_name()
    recv = None
    try:
        r = subprocess.run([str(NETNS), "--name", name, "--create"], capture_output=True,
                           text=True, timeout=30)
        assert r.returncode == 0, r.stderr
        assert name in namespaces()
        recv = subprocess.Popen([str(NETNS), "--name", name, "--exec", "--",
                                 sys.executable, "-c", MCAST_RECV],
                                stdout=subprocess.PIPE, text=True)
        assert recv.stdout.readline().strip() == "ready"
        r = subprocess.run([str(NETNS), "--name", name, "--exec", "--",
                            sys.executable, "-c", MCAST_SEND], timeout=30)
        assert r.returncode == 0
        out, _ = recv.communicate(timeout=20)
        assert out.strip() == "hello-spdp"
        assert name in namespaces(), "--exec must keep the namespace"
    finally:
        if recv is not None:
            stop(recv)
        r = subprocess.run([str(NETNS), "--name", name, "--delete"], capture_output=True,
                           text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    assert name not in namespaces()


def test_loopback_traffic_stays_in_the_namespace():
    """A datagram to 127.0.0.1:PORT inside the namespace does not reach the host's lo."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.settimeout(1.0)
    rc, _, err, _ = netns_run(
        f"python3 -c 'import socket; socket.socket(socket.AF_INET, socket.SOCK_DGRAM)"
        f".sendto(b\"x\", (\"127.0.0.1\", {port}))'", with_env=False)
    assert rc == 0, err
    with pytest.raises(socket.timeout):
        s.recv(10)
    s.close()


# --- the Fast DDS profile ------------------------------------------------------------------

def test_fastdds_profile_validates_against_the_fastdds_xsd():
    tool = VENV / "tools" / "fastdds" / "fastdds.py"
    r = subprocess.run([str(VENV / "bin" / "python"), str(tool), "xml", "validate", str(PROFILE)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Valid XML file" in r.stdout


LOG_LINE = re.compile(r"\[(\w+) (Warning|Error)\] (.*?)(?: -> Function \w+)?$")


def fastdds_log(with_profile):
    cmd = ("" if with_profile else "unset FASTDDS_DEFAULT_PROFILES_FILE; ") + \
        f'exec python3 "{HARNESS / "fastdds_warnings.py"}"'
    rc, out, err, _ = netns_run(cmd, extra_env={"ROS_DOMAIN_ID": str(100 + os.getpid() % 101)})
    text = re.sub(r"\x1b\[[0-9;]*m", "", out + err)
    assert rc == 0, text
    return {(m.group(1), m.group(2), m.group(3)) for m in map(LOG_LINE.search, text.splitlines()) if m}


def test_fastdds_accepts_the_profile_without_new_warnings():
    with_profile = fastdds_log(True)
    without = fastdds_log(False)
    assert not [w for w in with_profile if w[0] == "XMLPARSER" or w[1] == "Error"], with_profile
    assert with_profile <= without, f"the profile adds: {sorted(with_profile - without)}"


def heartbeat_rate(profile):
    rc, out, err, _ = netns_run(
        f'export FASTDDS_DEFAULT_PROFILES_FILE="{profile}"; '
        f'exec python3 "{HARNESS / "heartbeat_probe.py"}" --seconds 2', timeout=90)
    lines = [ln for ln in out.splitlines() if ln.startswith("{")]
    assert rc == 0 and lines, f"rc {rc}\nstdout:\n{out}\nstderr:\n{err}"
    return json.loads(lines[-1])


def test_writers_heartbeat_every_50_ms(tmp_path):
    """On the wire: a reliable writer with an unacknowledged sample heartbeats ~20 times/s.

    The same profile without its data_writer section (Fast DDS's 3 s default) is the
    control, so the check would notice if the heartbeat setting stopped being applied.
    """
    ours = heartbeat_rate(PROFILE)
    control = tmp_path / "no_heartbeat.xml"
    control.write_text(re.sub(r"<data_writer .*?</data_writer>", "", PROFILE.read_text(), flags=re.S))
    default = heartbeat_rate(control)
    assert 10 <= ours["per_second"] <= 30, ours
    assert default["heartbeats"] <= 2, default


# --- rclpy over DDS ------------------------------------------------------------------------

def test_rclpy_pub_sub_two_processes_in_one_loopback_namespace():
    count = 20
    rc, out, err, _ = netns_run(
        f'exec python3 "{HARNESS / "smoke_pubsub.py"}" --count {count} --timeout 30', timeout=120)
    lines = [ln for ln in out.splitlines() if ln.startswith("{")]
    assert lines, f"no summary (rc {rc})\nstdout:\n{out}\nstderr:\n{err}"
    s = json.loads(lines[-1])
    assert 100 <= s["domain"] <= 200
    assert s["sub"]["received"] == count, s
    assert s["sub"]["order"] == list(range(count)), s
    assert s["sub"]["mismatches"] == [], s
    assert s["pub"]["sent"] == count and s["pub"]["subscriber_left"], s
    assert s["ok"] and rc == 0, s
    assert not any(alive(pid) for pid in s["pids"]), "a role process outlived the test"
    print(f"domain {s['domain']}: {count} messages, first latency {s['sub']['first_latency_s']} s,"
          f" max {s['sub']['max_latency_s']} s, matched after {s['pub']['matched_after_s']} s")
