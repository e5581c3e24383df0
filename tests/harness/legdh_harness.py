"""The rclpy harness that drives `leg_dh node` over real DDS (Fast DDS, loopback namespace).

Pieces, used by the pytest files in this directory and by tests/bench/:

- `require_loopback_namespace()`: refuses to speak DDS unless `lo` is the only interface
  (run everything under launch_scripts/netns.sh).
- `NodeProcess`: the release binary `leg_dh node --ros-args --params-file FILE ...` as a
  child process with its own ROS_DOMAIN_ID, stdout/stderr in files, stopped by pid (SIGINT,
  then SIGKILL after a bounded wait) whatever happens.
- `Harness`: one rclpy context (its own domain id) + node + executor spinning in a
  background thread; publishers for the node's inputs and `Collector`s (thread-safe lists of
  (receive time, message)) for its outputs; `handshake()` waits until both directions are
  matched before anything is sent or timed.
- `Oracle`: Pinocchio on a URDF (`leg_dh urdf`), the independent FK the node is checked
  against; `diag_statuses()` turns a DiagnosticArray into dicts.
- `ns_topics(ns)`: the node's topics under a namespace (relative defaults); `Harness(...,
  topics=)` uses them. `command(..., pace=s)` keeps commands apart in time for the node's
  speed limits, which judge arrival times.
- `param_client()`, `get_params()`, `set_params()`, `set_params_atomically()`: the parameter
  services; `rosout_collector()`: /rosout lines of one node.
- `SyntheticTracker` / `TrackerThread`: tracked body poses that agree exactly with
  Pinocchio at given joint values (the tracked ankle is Pinocchio's foot), published at
  120 Hz; `random_walk()`: commands within a step and a rotation bound.
"""

from __future__ import annotations

import csv
import math
import os
import signal
import socket
import subprocess
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
JOINTS = (
    "body_align", "hip_flexion", "hip_adduction", "hip_rotation", "knee_flexion",
    "knee_sliding", "knee_varus", "knee_medial", "knee_gap", "knee_rotation",
)
NODE_NAME = "leg_dh"  # the node's name (and the params file's top-level key)
TOPICS = {
    "angles": "/leg/desired_joint_angles",
    "joint_states_in": "/leg/desired_joint_states",
    "pelvis": "/tracking/pelvis",
    "femur": "/tracking/femur",
    "tibia": "/tracking/tibia",
    "foot_target": "/leg/foot_target",
    "model_error": "/leg/model_error",
    "joint_states": "/leg/joint_states",
    "robot_description": "/robot_description",
    "diagnostics": "/diagnostics",
    "tf": "/tf",
    "tf_static": "/tf_static",
}


def ns_topics(ns):
    """TOPICS of a node in namespace `ns` (e.g. "/left_leg"): the node's default names are
    relative (leg/..., tracking/..., robot_description), /diagnostics, /tf and /tf_static
    absolute."""
    ns = "/" + ns.strip("/") if ns.strip("/") else ""
    return {k: v if k in ("diagnostics", "tf", "tf_static") else ns + v for k, v in TOPICS.items()}


def leg_dh_bin() -> str:
    return os.environ.get("LEG_DH_BIN", str(ROOT / "target" / "release" / "leg_dh"))


def unseen_patient(d, duration, to=None):
    """The simulator's unseen patient for `duration` s in `d` (no DDS), calibrated by
    `leg_dh calibrate` (over its first `to` s if given): (bag, CT config, calibrated file,
    calibrate's printout)."""
    bag, ct, cal = d / "U.mcap", d / "U.yaml", d / "U_calibrated.yaml"
    subprocess.run([leg_dh_bin(), "simulate", "--patient", "unseen", "--duration", str(duration),
                    "--out", str(bag)], check=True, capture_output=True, timeout=120)
    window = [] if to is None else ["--to", str(to)]
    r = subprocess.run([leg_dh_bin(), "calibrate", str(bag), "--config", str(ct), "-o", str(cal), *window],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, f"calibrate failed:\n{r.stdout}\n{r.stderr}"
    return bag, ct, cal, r.stdout


def replay_rows(bag, config, out):
    """`leg_dh replay BAG --config CONFIG` (no DDS): the rows of its errors.csv, as dicts."""
    subprocess.run([leg_dh_bin(), "replay", str(bag), "--config", str(config), "--out", str(out),
                    "--no-plots"], check=True, capture_output=True, text=True, timeout=120)
    with open(out / "errors.csv", newline="") as f:
        return list(csv.DictReader(f))


def require_loopback_namespace(who="harness"):
    names = sorted(n for _, n in socket.if_nameindex())
    if names != ["lo"]:
        raise RuntimeError(
            f"{who}: network interfaces {names}: DDS may only run in a loopback-only namespace; "
            "run under launch_scripts/netns.sh")


_domain_counter = [0]


def next_domain_id() -> int:
    """A fresh ROS_DOMAIN_ID per call (1..232), distinct within this process's run."""
    base = int(os.environ.get("LEGDH_DOMAIN_BASE", str(os.getpid() % 200)))
    _domain_counter[0] += 1
    return 1 + (base + _domain_counter[0]) % 232


def play_bag(harness, bag, linger, timeout, speed=1.0):
    """Plays `bag` with bag_player.py on the harness's domain (`speed` times the recorded
    pace); its JSON summary (the last `{...}` line), or an assertion naming the player's
    exit code and output."""
    import json
    import sys

    env = dict(os.environ, ROS_DOMAIN_ID=str(harness.domain_id))
    player = subprocess.Popen([sys.executable, str(ROOT / "tests" / "harness" / "bag_player.py"),
                               str(bag), "--linger", str(linger), "--speed", str(speed)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        out, err = player.communicate(timeout=timeout)
    finally:
        if player.poll() is None:
            player.kill()
            player.communicate()
    lines = [ln for ln in out.splitlines() if ln.startswith("{")]
    assert player.returncode == 0 and lines, f"player rc {player.returncode}\n{out}\n{err}"
    return json.loads(lines[-1])


def wait_until(pred, timeout, period=0.005):
    deadline = time.monotonic() + timeout
    while True:
        v = pred()
        if v:
            return v
        if time.monotonic() >= deadline:
            return v
        time.sleep(period)


# --- the node as a child process -----------------------------------------------------------

class NodeProcess:
    """`leg_dh node` with its own domain id; every instance is stopped by pid."""

    live: set = set()

    def __init__(self, params_file, domain_id, workdir, extra_args=(), name="node", env=None, cpus=None):
        self.params_file = Path(params_file)
        self.domain_id = domain_id
        self.workdir = Path(workdir)
        self.extra_args = list(extra_args)
        self.name = name
        self.env = env or {}
        # CPU affinity set before exec, so every thread the node makes inherits it
        # (what `taskset -c` in launch_scripts/node.sh does).
        self.cpus = set(cpus) if cpus else None
        self.proc = None
        self.starts = 0
        self.stdout_path = self.stderr_path = None

    def start(self):
        assert self.proc is None or self.proc.poll() is not None, "already running"
        self.starts += 1
        self.stdout_path = self.workdir / f"{self.name}.{self.starts}.stdout"
        self.stderr_path = self.workdir / f"{self.name}.{self.starts}.stderr"
        env = dict(os.environ, ROS_DOMAIN_ID=str(self.domain_id), **self.env)
        cmd = [leg_dh_bin(), "node", "--ros-args", "--params-file", str(self.params_file),
               *self.extra_args]
        self.cmd = cmd
        with open(self.stdout_path, "w") as out, open(self.stderr_path, "w") as err:
            self.proc = subprocess.Popen(cmd, stdout=out, stderr=err, stdin=subprocess.DEVNULL,
                                         env=env, cwd=self.workdir,
                                         preexec_fn=(lambda: os.sched_setaffinity(0, self.cpus)) if self.cpus else None)
        NodeProcess.live.add(self)
        return self

    @property
    def pid(self):
        return self.proc.pid

    def running(self):
        return self.proc is not None and self.proc.poll() is None

    def stop(self, sig=signal.SIGINT, timeout=5.0):
        """Sends `sig`, waits up to `timeout` s, then SIGKILL. Returns (exit code, seconds)."""
        if self.proc is None:
            return None, 0.0
        t0 = time.monotonic()
        if self.proc.poll() is None:
            try:
                self.proc.send_signal(sig)
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
        NodeProcess.live.discard(self)
        return self.proc.returncode, time.monotonic() - t0

    def kill(self):
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=10)
        NodeProcess.live.discard(self)

    def logs(self):
        parts = []
        for p in (self.stdout_path, self.stderr_path):
            if p and p.exists():
                text = p.read_text(errors="replace")
                parts.append(f"--- {p.name} ({len(text)} chars, tail) ---\n{text[-4000:]}")
        return "\n".join(parts)

    def stderr_text(self):
        return self.stderr_path.read_text(errors="replace") if self.stderr_path else ""

    def wait_up(self, timeout=10.0):
        """Until the node logs that it is up (its participant and endpoints exist)."""
        if not wait_until(lambda: " up (domain " in self.stderr_text() or not self.running(), timeout):
            raise TimeoutError(f"{self.name} not up within {timeout} s\n{self.logs()}")
        assert self.running(), f"{self.name} exited with {self.proc.returncode}\n{self.logs()}"
        return self

    @classmethod
    def kill_all(cls):
        for n in list(cls.live):
            n.kill()


# --- rclpy side ----------------------------------------------------------------------------

def qos(depth=10, reliable=True, transient_local=False):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient_local else DurabilityPolicy.VOLATILE)


class Collector:
    """Messages of one topic with their receive time (time.perf_counter_ns), thread-safe.

    `arrivals` keeps, per message, the time its DDS reader received it (the rmw's
    `received_timestamp`, system clock ns): when the answer reached this process, before
    the Python executor got to it.
    """

    def __init__(self, rewrite=None):
        self.rewrite = rewrite  # called on each message before it is kept
        self.items = []  # (recv_ns, msg)
        self.arrivals = []  # (received_timestamp, source_timestamp), time.time_ns clock
        self.cond = threading.Condition()

    def __call__(self, msg, info):
        t = time.perf_counter_ns()
        if self.rewrite is not None:
            self.rewrite(msg)
        with self.cond:
            self.items.append((t, msg))
            self.arrivals.append((info["received_timestamp"], info["source_timestamp"]))
            self.cond.notify_all()

    def __len__(self):
        with self.cond:
            return len(self.items)

    def msgs(self, start=0):
        with self.cond:
            return [m for _, m in self.items[start:]]

    def snapshot(self, start=0):
        with self.cond:
            return list(self.items[start:])

    def snapshot_arrivals(self, start=0):
        """(recv perf_counter_ns, (DDS received, source timestamp) ns, msg) from `start` on."""
        with self.cond:
            return [(t, a, m) for (t, m), a in zip(self.items[start:], self.arrivals[start:])]

    def clear(self):
        with self.cond:
            self.items.clear()
            self.arrivals.clear()

    def wait_for(self, pred, timeout, start=0):
        """First message (index >= start) with pred(msg) true, or None after `timeout` s."""
        deadline = time.monotonic() + timeout
        i = start
        with self.cond:
            while True:
                while i < len(self.items):
                    if pred(self.items[i][1]):
                        return self.items[i][1]
                    i += 1
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self.cond.wait(left)

    def wait_count(self, n, timeout):
        deadline = time.monotonic() + timeout
        with self.cond:
            while len(self.items) < n:
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                self.cond.wait(left)
            return len(self.items)


def tf_message_type():
    """tf2_msgs/msg/TFMessage, built for rclpy by launch_scripts/setup_ros.sh (as leg_msgs is)."""
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError as e:
        raise RuntimeError(
            f"tf2_msgs is not importable ({e}): launch_scripts/setup_ros.sh builds tf2_msgs for "
            "rclpy; run it (or setup_ros.sh --force) and source launch_scripts/env.sh") from e
    return TFMessage


def stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def make_stamp(ns: int):
    from builtin_interfaces.msg import Time

    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class Harness:
    """An rclpy context on its own domain, with the node's inputs and outputs wired up."""

    def __init__(self, domain_id, name="legdh_harness", tracking_qos_reliable=True,
                 collect=("foot_target", "model_error", "joint_states", "diagnostics",
                          "robot_description"), topics=None):
        require_loopback_namespace()
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped
        from leg_msgs.msg import LegJointAngles, ModelError
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState
        from std_msgs.msg import String

        self.rclpy = rclpy
        self.domain_id = domain_id
        self.topics = topics = dict(topics or TOPICS)
        self._last_send = None  # time.monotonic() of the last command sent
        # Commands are stamped on this host's clock when they are built, as a controller
        # stamps them (the node judges a stamp against its arrival). A test names a
        # command by an int tag instead; targets carry the real stamp back, and their
        # header is given the tag again on receipt.
        self._last_real = 0
        self._real_to_tag = {}
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.node = rclpy.create_node(f"{name}_{os.getpid()}_{domain_id}", context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self._extra_nodes = []
        self.pub = {
            "angles": self.node.create_publisher(LegJointAngles, topics["angles"], qos(100)),
            "joint_states_in": self.node.create_publisher(JointState, topics["joint_states_in"], qos(100)),
        }
        tq = qos(100, reliable=tracking_qos_reliable)
        for body in ("pelvis", "femur", "tibia"):
            self.pub[body] = self.node.create_publisher(PoseStamped, topics[body], tq)
        types = {"foot_target": PoseStamped, "model_error": ModelError, "joint_states": JointState,
                 "diagnostics": DiagnosticArray, "robot_description": String}
        if "tf" in collect or "tf_static" in collect:
            types["tf"] = types["tf_static"] = tf_message_type()
        self.col = {}
        self.sub = {}
        for key in collect:
            c = Collector(self.tag_target if key == "foot_target" else None)
            if key == "robot_description":
                q = qos(1, transient_local=True)
            elif key == "tf_static":
                q = qos(10, transient_local=True)
            else:
                q = qos(1000)
            self.sub[key] = self.node.create_subscription(types[key], topics[key], c, q)
            self.col[key] = c
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        try:
            self.executor.spin()
        except Exception:  # noqa: BLE001 - shutdown races end the spin
            pass

    def add_node(self, name):
        n = self.rclpy.create_node(f"{name}_{os.getpid()}_{self.domain_id}", context=self.ctx)
        self.executor.add_node(n)
        self._extra_nodes.append(n)
        return n

    def close(self):
        try:
            self.executor.shutdown(timeout_sec=2)
        except Exception:  # noqa: BLE001
            pass
        for n in self._extra_nodes:
            n.destroy_node()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.ctx)
        self._thread.join(timeout=5)

    # -- discovery -------------------------------------------------------------------------
    def handshake(self, timeout=15.0, inputs=("angles",), outputs=("foot_target",)):
        """Until the node's subscriptions match our publishers and its publishers our readers."""
        def ok():
            return (all(self.pub[k].get_subscription_count() > 0 for k in inputs)
                    and all(self.sub[k].get_publisher_count() > 0 for k in outputs))
        if not wait_until(ok, timeout):
            state = {k: self.pub[k].get_subscription_count() for k in inputs}
            state.update({k: self.sub[k].get_publisher_count() for k in outputs})
            seen = sorted(f"{ns.rstrip('/')}/{n}" for n, ns in self.node.get_node_names_and_namespaces())
            sockets = subprocess.run(["ss", "-uanp"], capture_output=True, text=True).stdout
            raise TimeoutError(f"{self.node.get_name()}: no handshake with the node within {timeout} s: "
                               f"{state}; nodes in domain {self.domain_id}'s graph: {seen}\n"
                               f"UDP sockets in this namespace:\n{sockets}")
        # Matched on both sides of each endpoint pair; the 50 ms heartbeat profile repairs the
        # rest. A short settle keeps the first sample from racing the remote reader's match.
        time.sleep(0.1)

    # -- inputs ----------------------------------------------------------------------------
    def real_stamp(self, tag=None):
        """A fresh stamp on this host's clock (strictly increasing), remembered for `tag`."""
        real = max(time.time_ns(), self._last_real + 1)
        self._last_real = real
        if tag is not None:
            self._real_to_tag[real] = tag
        return make_stamp(real)

    def _stamp(self, stamp):
        """An int is a tag (stamped now); a builtin_interfaces Time is sent as it is."""
        if stamp is None or isinstance(stamp, int):
            return self.real_stamp(stamp)
        return stamp

    def tag_target(self, msg):
        tag = self._real_to_tag.get(stamp_ns(msg.header.stamp))
        if tag is not None:
            msg.header.stamp = make_stamp(tag)

    def angles_msg(self, values: dict | None = None, stamp=None, procedure="", frame_id=""):
        """A command stamped now (`stamp`: an int tag the target will carry, or a Time)."""
        from leg_msgs.msg import LegJointAngles

        m = LegJointAngles()
        for j, v in (values or {}).items():
            setattr(m, j, float(v))
        m.header.stamp = self._stamp(stamp)
        m.header.frame_id = frame_id
        m.procedure = procedure
        return m

    def _pace(self, pace):
        """Waits until `pace` s have passed since the last command this harness sent: the
        node's speed limits (max_foot_speed, max_foot_angular_speed) judge commands by
        their arrival times, so a test that means a step to be valid sends it no sooner
        than the step's length allows."""
        if pace and self._last_send is not None:
            left = self._last_send + pace - time.monotonic()
            if left > 0:
                time.sleep(left)
        self._last_send = time.monotonic()

    def send_angles(self, values=None, stamp=None, procedure="", pace=0.0):
        self._pace(pace)
        m = self.angles_msg(values, stamp, procedure)
        self.pub["angles"].publish(m)
        return m

    def send_joint_state(self, names, positions, stamp=None, pace=0.0):
        from sensor_msgs.msg import JointState

        m = JointState()
        m.name = list(names)
        m.position = [float(p) for p in positions]
        self._pace(pace)
        m.header.stamp = self._stamp(stamp)
        self.pub["joint_states_in"].publish(m)
        return m

    def command(self, values=None, stamp=None, procedure="", timeout=3.0, joint_state=None, pace=0.0):
        """Sends one command and waits for the foot_target carrying its stamp (or None).
        `pace`: at least this many s after the previous command (see `_pace`)."""
        start = len(self.col["foot_target"])
        if joint_state is not None:
            self.send_joint_state(*joint_state, stamp=stamp, pace=pace)
        else:
            self.send_angles(values, stamp, procedure, pace=pace)
        want = stamp
        return self.col["foot_target"].wait_for(
            lambda m: stamp_ns(m.header.stamp) == want, timeout, start=start)


# --- diagnostics ---------------------------------------------------------------------------

def diag_statuses(array):
    """[{name, level, message, values: {key: value}}] of a DiagnosticArray."""
    out = []
    for s in array.status:
        level = s.level if isinstance(s.level, int) else int.from_bytes(s.level, "little")
        out.append({"name": s.name, "level": level, "message": s.message,
                    "hardware_id": s.hardware_id, "values": {kv.key: kv.value for kv in s.values}})
    return out


def find_status(array, kind):
    """The status whose name mentions `kind` ("command" or "track"), or None."""
    for s in diag_statuses(array):
        if kind in s["name"].lower():
            return s
    return None


def commands_status(harness, start, pred, timeout):
    """The first commands status from /diagnostics message `start` on that satisfies `pred`."""
    msg = harness.col["diagnostics"].wait_for(
        lambda a: (s := find_status(a, "command")) is not None and pred(s), timeout, start=start)
    return find_status(msg, "command") if msg is not None else None


OK, WARN, ERROR, STALE = 0, 1, 2, 3


def rosout_collector(harness, node_name=None, timeout=10.0):
    """A Collector of /rosout (rcl_interfaces/msg/Log), optionally only `node_name`'s lines,
    once the node's /rosout writer is matched."""
    from rcl_interfaces.msg import Log

    col = Collector()
    if node_name is None:
        cb = col
    else:
        def cb(msg, info):
            if node_name in msg.name:
                col(msg, info)
    harness.node.create_subscription(Log, "/rosout", cb, qos(1000))
    own = 1 + len(harness._extra_nodes)  # each rclpy node of the harness has its own /rosout writer
    assert wait_until(lambda: harness.node.count_publishers("/rosout") > own, timeout), \
        "no /rosout publisher besides the harness's own"
    time.sleep(0.3)
    return col


# --- parameters (the services `ros2 param` uses) -------------------------------------------

def call(future, timeout=10.0):
    assert wait_until(future.done, timeout), "service call timed out"
    return future.result()


def param_client(harness, node_name=NODE_NAME, timeout=10.0):
    """rclpy's AsyncParameterClient for `node_name` ("leg_dh", or "/left_leg/left_leg")."""
    from rclpy.parameter_client import AsyncParameterClient

    c = AsyncParameterClient(harness.node, node_name)
    assert c.wait_for_services(timeout_sec=timeout), \
        f"parameter services of {node_name} not found: {harness.node.get_service_names_and_types()}"
    return c


def get_params(client, names):
    from rclpy.parameter import parameter_value_to_python

    r = call(client.get_parameters(list(names)))
    return [parameter_value_to_python(v) for v in r.values]


def set_params(client, params):
    """SetParameters: [SetParametersResult], one per parameter (rclpy Parameter or msg)."""
    return call(client.set_parameters(list(params))).results


def set_params_atomically(client, params):
    return call(client.set_parameters_atomically(list(params))).result


def dump_params(client):
    """{name: Python value} of every parameter, gathered as `ros2 param dump` does:
    ListParameters (no prefix, recursive), then GetParameters of every listed name."""
    from rclpy.parameter import parameter_value_to_python

    names = sorted(call(client.list_parameters([], 0)).result.names)
    values = call(client.get_parameters(names)).values
    assert len(values) == len(names), (len(values), len(names))
    return {n: parameter_value_to_python(v) for n, v in zip(names, values)}


def parameter_events_collector(harness, node_fqn="/" + NODE_NAME, timeout=10.0):
    """A Collector of /parameter_events (rcl_interfaces/msg/ParameterEvent) of the node
    `node_fqn`, once its /parameter_events writer is matched (QoS as rclcpp's
    ParameterEventsQoS: reliable, volatile, depth 1000)."""
    from rcl_interfaces.msg import ParameterEvent

    col = Collector()

    def cb(msg, info):
        if msg.node == node_fqn:
            col(msg, info)

    harness.node.create_subscription(ParameterEvent, "/parameter_events", cb, qos(1000))
    ns, _, name = node_fqn.rpartition("/")

    def matched():
        return any(i.node_name == name and i.node_namespace == (ns or "/")
                   for i in harness.node.get_publishers_info_by_topic("/parameter_events"))
    assert wait_until(matched, timeout), f"no /parameter_events publisher of {node_fqn}"
    time.sleep(0.3)
    return col


def event_values(event):
    """{name: Python value} of a ParameterEvent's new and changed parameters."""
    from rclpy.parameter import parameter_value_to_python

    return {p.name: parameter_value_to_python(p.value)
            for p in list(event.new_parameters) + list(event.changed_parameters)}


# --- the oracle ----------------------------------------------------------------------------

class Oracle:
    """Pinocchio's FK of the `foot` frame (in the URDF root `pelvis`) on a URDF."""

    def __init__(self, urdf_path=None, xml=None):
        import pinocchio as pin

        self.pin = pin
        if xml is not None:
            self.model = pin.buildModelFromXML(xml)
        else:
            self.model = pin.buildModelFromUrdf(str(urdf_path))
        self.data = self.model.createData()
        self.foot_id = self.model.getFrameId("foot")
        self.idx = {j: self.model.joints[self.model.getJointId(j)].idx_q for j in JOINTS}

    def foot(self, values: dict):
        return self.frame("foot", values)

    def frame(self, name, values: dict):
        """(position, rotation) of URDF link `name` in the root `pelvis` at `values`."""
        q = self.pin.neutral(self.model)
        for j, v in values.items():
            q[self.idx[j]] = v
        self.pin.framesForwardKinematics(self.model, self.data, q)
        m = self.data.oMf[self.model.getFrameId(name)]
        return np.array(m.translation), np.array(m.rotation)

    def transform(self, name, values: dict):
        """The 4x4 pose of link `name` in `pelvis`."""
        p, r = self.frame(name, values)
        return homogeneous(r, p)

    def limits(self):
        lo = {j: float(self.model.lowerPositionLimit[self.idx[j]]) for j in JOINTS}
        hi = {j: float(self.model.upperPositionLimit[self.idx[j]]) for j in JOINTS}
        return lo, hi


def status_kib(pid, *keys):
    """The named kB fields of /proc/PID/status ("VmRSS", "VmHWM"), in the order asked."""
    found = {}
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            key, _, rest = line.partition(":")
            if key in keys:
                found[key] = int(rest.split()[0])
    missing = [k for k in keys if k not in found]
    if missing:
        raise RuntimeError(f"no {', '.join(missing)} in /proc/{pid}/status")
    return tuple(found[k] for k in keys)


def check_foot(msg, oracle, values):
    """`msg` is the foot target of `values`: Pinocchio's foot pose to 1e-9."""
    assert msg is not None, f"no foot target for {values}"
    p, r = pose_arrays(msg)
    p_ref, r_ref = oracle.foot(values)
    assert np.max(np.abs(p - p_ref)) < 1e-9 and np.max(np.abs(r - r_ref)) < 1e-9


def pose_arrays(pose_stamped):
    p = pose_stamped.pose.position
    o = pose_stamped.pose.orientation
    return np.array([p.x, p.y, p.z]), quat_to_matrix(o.x, o.y, o.z, o.w)


def quat_to_matrix(x, y, z, w):
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def urdf_for(params_file, out_path):
    subprocess.run([leg_dh_bin(), "urdf", "--config", str(params_file), "-o", str(out_path)],
                   check=True, capture_output=True, timeout=60)
    return Path(out_path)


def write_params(path, extra_yaml="", base=None, relaxed=True):
    """A params file: `base` (a file's text) or the defaults, plus nested YAML lines.

    `relaxed`: two defaults are eased for tests that are not about them. A command may
    arrive 0.5 s later than the stream's others (not 0.1 s), since a loaded 2-core CI
    machine stalls a process for longer than 0.1 s now and then; and a node checks the graph
    for a namesake after 0.5 s of discovery (not 2 s), which loopback discovery needs far
    less than. test_node_motion_window.py runs both at their defaults."""
    path = Path(path)
    if base is not None:
        text = Path(base).read_text()
    else:
        text = f"{NODE_NAME}:\n  ros__parameters:\n"
        text += "    procedure: full\n"
        if relaxed:
            text += "    command_max_delay: 0.5\n    startup_discovery_wait: 0.5\n"
    if extra_yaml:
        text = text.rstrip("\n") + "\n" + extra_yaml
    path.write_text(text)
    return path


def homogeneous(r, p):
    t = np.eye(4)
    t[:3, :3] = r
    t[:3, 3] = p
    return t


def axis_rotation(axis, angle):
    """The rotation matrix of `angle` rad about `axis` (Rodrigues)."""
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    x, y, z = axis
    c, s = math.cos(angle), math.sin(angle)
    k = 1 - c
    return np.array([[c + x * x * k, x * y * k - z * s, x * z * k + y * s],
                     [y * x * k + z * s, c + y * y * k, y * z * k - x * s],
                     [z * x * k - y * s, z * y * k + x * s, c + z * z * k]])


def rotation_angle(r_a, r_b):
    """The angle (rad) of the rotation between two orientations."""
    c = (np.trace(np.asarray(r_a).T @ np.asarray(r_b)) - 1.0) / 2.0
    return float(math.acos(max(-1.0, min(1.0, c))))


def matrix_to_quat(r):
    """(x, y, z, w) of a rotation matrix (Shepperd's method)."""
    r = np.asarray(r)
    tr = np.trace(r)
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        w, x, y, z = 0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        w, x, y, z = (r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s
    elif r[1, 1] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        w, x, y, z = (r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        w, x, y, z = (r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s
    return (x, y, z, w)


def random_walk(oracle, rng, count, max_step, max_turn, margin=0.95, free=JOINTS):
    """`count` joint vectors from the straight leg towards random goals inside the limits
    (times `margin`), in the fewest equal substeps whose every foot step is at most
    `max_step` m and `max_turn` rad (Pinocchio decides)."""
    lo, hi = oracle.limits()
    lo = np.array([lo[j] * margin if j in free else 0.0 for j in JOINTS])
    hi = np.array([hi[j] * margin if j in free else 0.0 for j in JOINTS])
    cur = np.zeros(len(JOINTS))
    cur_foot = oracle.foot(dict(zip(JOINTS, cur)))
    out = []
    while len(out) < count:
        goal = rng.uniform(lo, hi)
        n = 1
        while True:  # fewest equal substeps whose every foot step is below max_step and max_turn
            path = [cur + (goal - cur) * (k / n) for k in range(1, n + 1)]
            feet = [oracle.foot(dict(zip(JOINTS, p))) for p in path]
            prev = [cur_foot] + feet[:-1]
            steps = [np.linalg.norm(b[0] - a[0]) for a, b in zip(prev, feet)]
            turns = [rotation_angle(a[1], b[1]) for a, b in zip(prev, feet)]
            if max(steps) <= max_step and max(turns) <= max_turn:
                break
            n *= 2
        out.extend(path)
        cur, cur_foot = path[-1], feet[-1]
    return [dict(zip(JOINTS, map(float, p))) for p in out[:count]]


# W (DH frame 0) from the URDF root `pelvis`: T_pelvis_W = Rz(-pi/2), so W_from_pelvis = Rz(+pi/2).
W_FROM_PELVIS = homogeneous(np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), np.zeros(3))


class SyntheticTracker:
    """Tracked rigid-body poses that agree exactly with the model, for the default femur and
    tibia calibration (config/default.yaml: each body's frame lies on its segment, with W's
    axes, at the straight leg) and a given pelvis calibration and pelvis pose.

    `track_from_body`: the pelvis body's 4x4 pose in the tracker frame; `hip_center`,
    `model_frame_orientation`: calibration.pelvis.* (W in the pelvis body). The femur body
    moves with the URDF link `femur`, the tibia body with `tibia` (Pinocchio decides where
    they are), so the node's measurement must recover the joint values, and the tracked
    ankle (the tibia body's pose applied to calibration.tibia.ankle_center) is Pinocchio's
    `foot`. Right leg, body_align 0 (W's origin is the measured hip center)."""

    def __init__(self, oracle, track_from_body, hip_center=(0.0, 0.0, 0.0),
                 model_frame_orientation=(0.0, 0.0, 0.0, 1.0), femur_length=0.453, tibia_length=0.372,
                 frame_id="world"):
        self.oracle = oracle
        self.frame_id = frame_id
        self.track_from_body = np.asarray(track_from_body, dtype=float)
        body_from_w = homogeneous(quat_to_matrix(*model_frame_orientation), np.array(hip_center, dtype=float))
        self.track_from_w = self.track_from_body @ body_from_w
        self.track_from_pelvis = self.track_from_w @ W_FROM_PELVIS  # the URDF root in the tracker
        self.femur_length, self.tibia_length = femur_length, tibia_length
        straight = {}
        self._femur0 = np.linalg.inv(oracle.transform("femur", straight))
        self._tibia0 = np.linalg.inv(oracle.transform("tibia", straight))

    def bodies(self, values):
        """{"pelvis" | "femur" | "tibia": 4x4 body pose in the tracker frame} at `values`."""
        assert values.get("body_align", 0.0) == 0.0
        w_from_pel = W_FROM_PELVIS
        pel_from_w = np.linalg.inv(w_from_pel)
        femur_w = w_from_pel @ self.oracle.transform("femur", values) @ self._femur0 @ pel_from_w
        tibia0_w = homogeneous(np.eye(3), np.array([0.0, 0.0, -self.femur_length]))
        tibia_w = w_from_pel @ self.oracle.transform("tibia", values) @ self._tibia0 @ pel_from_w @ tibia0_w
        return {"pelvis": self.track_from_body, "femur": self.track_from_w @ femur_w,
                "tibia": self.track_from_w @ tibia_w}

    def tracked_ankle(self, values):
        """The tibia body's pose applied to calibration.tibia.ankle_center (0, 0, -L10)."""
        t = self.bodies(values)["tibia"]
        return t[:3, :3] @ np.array([0.0, 0.0, -self.tibia_length]) + t[:3, 3]

    def foot_in_tracker(self, values):
        """Pinocchio's foot pose (4x4) carried into the tracker frame."""
        return self.track_from_pelvis @ self.oracle.transform("foot", values)

    def messages(self, values, stamp_ns_):
        """{"pelvis" | "femur" | "tibia": PoseStamped} with one stamp."""
        from geometry_msgs.msg import PoseStamped

        out = {}
        for body, t in self.bodies(values).items():
            m = PoseStamped()
            m.header.stamp = make_stamp(stamp_ns_)
            m.header.frame_id = self.frame_id
            m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in t[:3, 3])
            qx, qy, qz, qw = matrix_to_quat(t[:3, :3])
            m.pose.orientation.x, m.pose.orientation.y = qx, qy
            m.pose.orientation.z, m.pose.orientation.w = qz, qw
            out[body] = m
        return out


class TrackerThread:
    """Publishes SyntheticTracker poses at `rate` Hz with fresh stamps (the harness's clock)
    until stopped; `bodies` picks which of pelvis/femur/tibia go out; `values` and `bodies`
    may be changed while it runs. Always stop it (a context manager)."""

    def __init__(self, harness, tracker, values, rate=120.0, bodies=("pelvis", "femur", "tibia")):
        self.h, self.tracker, self.values, self.rate, self.bodies = harness, tracker, dict(values), rate, bodies
        self.stamps = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        period = 1.0 / self.rate
        nxt = time.monotonic()
        while not self._stop.is_set():
            now = self.h.node.get_clock().now().nanoseconds
            msgs = self.tracker.messages(self.values, now)
            for body in self.bodies:
                self.h.pub[body].publish(msgs[body])
            self.stamps.append(now)
            nxt += period
            left = nxt - time.monotonic()
            if left > 0:
                time.sleep(left)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self.stop()

    def stop(self):
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5)
