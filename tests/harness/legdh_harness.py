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
"""

from __future__ import annotations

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
}


def leg_dh_bin() -> str:
    return os.environ.get("LEG_DH_BIN", str(ROOT / "target" / "release" / "leg_dh"))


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

    def __init__(self):
        self.items = []  # (recv_ns, msg)
        self.arrivals = []  # (received_timestamp, source_timestamp), time.time_ns clock
        self.cond = threading.Condition()

    def __call__(self, msg, info):
        t = time.perf_counter_ns()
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


def stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def make_stamp(ns: int):
    from builtin_interfaces.msg import Time

    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class Harness:
    """An rclpy context on its own domain, with the node's inputs and outputs wired up."""

    def __init__(self, domain_id, name="legdh_harness", tracking_qos_reliable=True,
                 collect=("foot_target", "model_error", "joint_states", "diagnostics",
                          "robot_description")):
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
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.node = rclpy.create_node(f"{name}_{os.getpid()}_{domain_id}", context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self._extra_nodes = []
        self.pub = {
            "angles": self.node.create_publisher(LegJointAngles, TOPICS["angles"], qos(100)),
            "joint_states_in": self.node.create_publisher(JointState, TOPICS["joint_states_in"], qos(100)),
        }
        tq = qos(100, reliable=tracking_qos_reliable)
        for body in ("pelvis", "femur", "tibia"):
            self.pub[body] = self.node.create_publisher(PoseStamped, TOPICS[body], tq)
        types = {"foot_target": PoseStamped, "model_error": ModelError, "joint_states": JointState,
                 "diagnostics": DiagnosticArray, "robot_description": String}
        self.col = {}
        self.sub = {}
        for key in collect:
            c = Collector()
            q = qos(1, transient_local=True) if key == "robot_description" else qos(1000)
            self.sub[key] = self.node.create_subscription(types[key], TOPICS[key], c, q)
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
            raise TimeoutError(f"no handshake with the node within {timeout} s: {state}")
        # Matched on both sides of each endpoint pair; the 50 ms heartbeat profile repairs the
        # rest. A short settle keeps the first sample from racing the remote reader's match.
        time.sleep(0.1)

    # -- inputs ----------------------------------------------------------------------------
    def angles_msg(self, values: dict | None = None, stamp=None, procedure="", frame_id=""):
        from leg_msgs.msg import LegJointAngles

        m = LegJointAngles()
        for j, v in (values or {}).items():
            setattr(m, j, float(v))
        if stamp is not None:
            m.header.stamp = make_stamp(stamp) if isinstance(stamp, int) else stamp
        m.header.frame_id = frame_id
        m.procedure = procedure
        return m

    def send_angles(self, values=None, stamp=None, procedure=""):
        m = self.angles_msg(values, stamp, procedure)
        self.pub["angles"].publish(m)
        return m

    def send_joint_state(self, names, positions, stamp=None):
        from sensor_msgs.msg import JointState

        m = JointState()
        m.name = list(names)
        m.position = [float(p) for p in positions]
        if stamp is not None:
            m.header.stamp = make_stamp(stamp)
        self.pub["joint_states_in"].publish(m)
        return m

    def command(self, values=None, stamp=None, procedure="", timeout=3.0, joint_state=None):
        """Sends one command and waits for the foot_target carrying its stamp (or None)."""
        start = len(self.col["foot_target"])
        if joint_state is not None:
            self.send_joint_state(*joint_state, stamp=stamp)
        else:
            self.send_angles(values, stamp, procedure)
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
        q = self.pin.neutral(self.model)
        for j, v in values.items():
            q[self.idx[j]] = v
        self.pin.framesForwardKinematics(self.model, self.data, q)
        m = self.data.oMf[self.foot_id]
        return np.array(m.translation), np.array(m.rotation)

    def limits(self):
        lo = {j: float(self.model.lowerPositionLimit[self.idx[j]]) for j in JOINTS}
        hi = {j: float(self.model.upperPositionLimit[self.idx[j]]) for j in JOINTS}
        return lo, hi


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


def write_params(path, extra_yaml="", base=None):
    """A params file: `base` (a file's text) or the defaults, plus nested YAML lines."""
    path = Path(path)
    if base is not None:
        text = Path(base).read_text()
    else:
        text = f"{NODE_NAME}:\n  ros__parameters:\n"
        text += "    procedure: full\n"
    if extra_yaml:
        text = text.rstrip("\n") + "\n" + extra_yaml
    path.write_text(text)
    return path
