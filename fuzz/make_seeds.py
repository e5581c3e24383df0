"""Writes the seed corpus of the fuzz targets (fuzz/corpus/TARGET/) from real sources:
messages serialised by rclpy, bags written by `leg_dh simulate` (recompressed with the
mcap package), config/default.yaml and the simulated session's params file.

usage (from the repository root, after launch_scripts/setup_ros.sh and a release build):
  . launch_scripts/env.sh && .venv/bin/python fuzz/make_seeds.py [LEG_DH_BIN]

The framings are the targets' own (see each fuzz_targets/*.rs): node_inputs is
`[setup u8]` then `[kind u8][dt_ms u8][len u16 LE][payload]` records; bag_read is
`[mode u8][yaml_len u16 LE][metadata.yaml][mcap]`.
"""

import io
import os
import shutil
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

from geometry_msgs.msg import PoseStamped
from leg_msgs.msg import LegJointAngles
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import (
    DescribeParameters,
    GetParameters,
    GetParameterTypes,
    ListParameters,
    SetParameters,
    SetParametersAtomically,
)
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

root = Path(__file__).resolve().parent.parent
corpus = root / "fuzz" / "corpus"
binary = sys.argv[1] if len(sys.argv) > 1 else str(root / "target" / "release" / "leg_dh")

JOINTS = [
    "body_align", "hip_flexion", "hip_adduction", "hip_rotation", "knee_flexion",
    "knee_sliding", "knee_varus", "knee_medial", "knee_gap", "knee_rotation",
]


def put(target, name, data):
    d = corpus / target
    d.mkdir(parents=True, exist_ok=True)
    (d / name).write_bytes(data)


def frame(kind, payload=b"", dt_ms=10):
    return struct.pack("<BBH", kind, dt_ms, len(payload)) + payload


def list_request_be():
    """ListParameters request {prefixes: [patient], depth: 1} in big-endian CDR (rclpy
    writes little endian only): u32 count, u32 length + "patient\\0", u64 at offset 16."""
    return b"\x00\x00\x00\x00" + struct.pack(">II8sQ", 1, 8, b"patient\x00", 1)


def param(name, ptype, **kw):
    v = ParameterValue(type=ptype, **kw)
    return Parameter(name=name, value=v)


def simulate(tmp):
    bag = tmp / "session.mcap"
    subprocess.run(
        [binary, "simulate", "--out", str(bag), "--duration", "0.2", "--rate", "10"],
        check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    return bag


def recompress(src, compression):
    out = io.BytesIO()
    w = Writer(out, compression=compression, chunk_size=1024)
    w.start(profile="ros2", library="leg_dh fuzz seeds")
    with open(src, "rb") as f:
        r = make_reader(f)
        schemas, channels = {}, {}
        for schema, channel, msg in r.iter_messages():
            if schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = w.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id], channel.metadata
                )
            w.add_message(channels[channel.id], msg.log_time, msg.data, msg.publish_time, msg.sequence)
    w.finish()
    return out.getvalue()


def tracking_payloads(bag):
    """The first pelvis, femur and tibia poses of the simulated session, as recorded."""
    first = {}
    with open(bag, "rb") as f:
        for schema, channel, msg in make_reader(f).iter_messages():
            if schema.name != "geometry_msgs/msg/PoseStamped":
                continue
            for body in ("pelvis", "femur", "tibia"):
                if body in channel.topic and body not in first:
                    first[body] = msg.data
    return [first["pelvis"], first["femur"], first["tibia"]]


def metadata(bag_bytes_len, topics):
    listed = "\n".join(
        f"    - topic_metadata:\n        name: {t}\n        type: geometry_msgs/msg/PoseStamped\n"
        f"        serialization_format: cdr\n        offered_qos_profiles: []\n"
        f"        type_description_hash: ''\n      message_count: 2"
        for t in topics
    )
    return (
        "rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n"
        "  duration:\n    nanoseconds: 200000000\n  starting_time:\n"
        "    nanoseconds_since_epoch: 1700000000000000000\n  message_count: 6\n"
        f"  topics_with_message_count:\n{listed}\n"
        "  compression_format: ''\n  compression_mode: ''\n"
        "  relative_file_paths:\n    - bag_0.mcap\n  files:\n    - path: bag_0.mcap\n"
        "      starting_time:\n        nanoseconds_since_epoch: 1700000000000000000\n"
        "      duration:\n        nanoseconds: 200000000\n      message_count: 6\n"
        "  custom_data: ~\n  ros_distro: kilted\n"
    ).encode()


def node_inputs(poses):
    a = LegJointAngles(knee_flexion=0.5, hip_flexion=0.3, procedure="")
    a.header.stamp.sec = 1700000000
    a.header.frame_id = "pelvis"
    js = JointState(name=["knee_flexion", "hip_flexion"], position=[0.4, 0.2])
    js.header.frame_id = "pelvis"
    p = PoseStamped()
    p.header.frame_id = "world"
    p.pose.orientation.w = 1.0
    angles, states = serialize_message(a), serialize_message(js)
    femur = param("patient.femur_length", ParameterType.PARAMETER_DOUBLE, double_value=0.46)
    wrong = param("patient.femur_length", ParameterType.PARAMETER_INTEGER, integer_value=1)
    knots = param(
        "coupling.flexion_knots", ParameterType.PARAMETER_DOUBLE_ARRAY,
        double_array_value=[0.0, 1.0, 1.5, 2.0],
    )
    proc = param(
        "procedures.knee_only", ParameterType.PARAMETER_STRING_ARRAY,
        string_array_value=["knee_flexion", "knee_sliding"],
    )
    learn = param("coupling.learn", ParameterType.PARAMETER_BOOL, bool_value=True)
    requests = {
        5: serialize_message(GetParameters.Request(names=["patient.femur_length", "nope"])),
        6: serialize_message(GetParameterTypes.Request(names=["procedures.full", ""])),
        7: serialize_message(SetParameters.Request(parameters=[femur, wrong, proc])),
        8: serialize_message(SetParametersAtomically.Request(parameters=[knots, femur])),
        9: serialize_message(ListParameters.Request(prefixes=["patient", "joint_limits"], depth=1)),
        10: serialize_message(DescribeParameters.Request(names=["coupling.flexion_knots", "x"])),
        11: serialize_message(Trigger.Request()),
    }
    t = "node_inputs"
    put(t, "angles", b"\x00" + frame(0, angles))
    put(t, "joint_state", b"\x00" + frame(1, states))
    put(t, "pose_plain", b"\x00" + frame(2, serialize_message(p)))
    put(t, "tracked_sample", b"\x00" + b"".join(frame(2 + i, poses[i], 1) for i in range(3)))
    for kind, body in requests.items():
        put(t, f"service_{kind}", b"\x00" + frame(kind, body))
    put(t, "list_big_endian", b"\x00" + frame(9, list_request_be()))
    put(t, "timers", b"\x00" + frame(12) + frame(13) + frame(14) + frame(15))
    # Learning on, a tracked sample, the learner's estimate applied, a command after it.
    session = (
        b"\x01"
        + frame(8, serialize_message(SetParametersAtomically.Request(parameters=[learn])))
        + b"".join(frame(2 + i, poses[i], 1) for i in range(3))
        + frame(14, b"", 250)
        + frame(11, requests[11])
        + frame(0, angles)
        + frame(13)
    )
    put(t, "session_learning", session)
    # Targets in the tracker's frame: stale pelvis, then a pelvis, then a command.
    put(t, "tracker_frame", b"\x02" + frame(0, angles) + frame(2, poses[0]) + frame(0, angles, 1))


def bags(tmp, bag):
    t = "bag_read"
    plain = bag.read_bytes()
    none = recompress(bag, CompressionType.NONE)
    put(t, "simulated_writer", b"\x00\x00\x00" + plain)
    put(t, "none", b"\x00\x00\x00" + none)
    put(t, "zstd", b"\x00\x00\x00" + recompress(bag, CompressionType.ZSTD))
    put(t, "lz4", b"\x00\x00\x00" + recompress(bag, CompressionType.LZ4))
    with open(bag, "rb") as f:
        topics = [c.topic for c in make_reader(f).get_summary().channels.values()]
    meta = metadata(len(plain), topics[:3])
    put(t, "rosbag2_dir", b"\x01" + struct.pack("<H", len(meta)) + meta + plain)


def texts(tmp, bag):
    default = (root / "config" / "default.yaml").read_bytes()
    session = bag.with_suffix(".yaml").read_bytes()
    wildcard = (
        b"/**:\n  ros__parameters:\n    patient: {side: left, femur_length: 0.5}\n"
        b"leg_dh:\n  ros__parameters:\n    patient: {femur_length: 0.41}\n"
    )
    partial = b"leg_dh:\n  ros__parameters:\n    joint_limits:\n      knee_flexion: {upper: 2.0}\n"
    procs = (
        b"leg_dh:\n  ros__parameters:\n    procedure: knee\n    procedures:\n"
        b"      knee: [knee_flexion, knee_sliding, knee_varus]\n"
    )
    for name, text in [("default", default), ("session", session), ("wildcard", wildcard),
                       ("partial", partial), ("procedures", procs)]:
        put("config_yaml", name, text)
    put("params_file", "default", b"\x00" + default)
    put("params_file", "session", b"\x00" + session)
    put("params_file", "namespaced", b"\x01" + b"/left/leg_dh:\n  ros__parameters:\n    publish_tf: false\n")
    put("params_file", "two_files", b"\x00" + wildcard + b"\x00" + procs)
    put("params_file", "other_node", b"\x03" + wildcard)


def args():
    lines = {
        "params": ["--ros-args", "-p", "patient.femur_length:=0.46", "-p", "frame_prefix:="],
        "remaps": ["--ros-args", "-r", "__node:=left_leg", "-r", "__ns:=/robot",
                   "-r", "leg/foot_target:=~/target", "-r", "/tf:=tf_leg"],
        "file_and_log": ["--ros-args", "--params-file", "config/default.yaml",
                         "--log-level", "debug", "--", "--ros-args", "--enable-rosout-logs"],
        "list_param": ["--ros-args", "-p", "procedures.knee:=[knee_flexion, knee_gap]",
                       "-p", "coupling.learn:=true", "-p", "publish_tf:=False"],
        "bad": ["--ros-args", "-x"],
    }
    for name, argv in lines.items():
        put("ros_args", name, "\0".join(argv).encode())


def fk():
    zero = "0 0 0 0 0 0 0 0 0 0\n"
    put("fk_lines", "anatomical", ("\x00" + zero + "# comment\n\n[0, 0.3, 0.1, 0, 0.5, 0, 0, 0, 0, 0]\n").encode())
    put("fk_lines", "dh", ("\x01" + zero + "0,0,0,0,1.2,0.01,0,0,0,0\n").encode())
    put("fk_lines", "procedure_rejects", ("\x04" + "0 0 0 0 3.5 0 0 0 0 0\n1 2 3\nx 0 0 0 0 0 0 0 0 0\n").encode())


def main():
    tmp = Path(tempfile.mkdtemp(prefix="leg_dh_seeds_"))
    try:
        bag = simulate(tmp)
        node_inputs(tracking_payloads(bag))
        bags(tmp, bag)
        texts(tmp, bag)
        args()
        fk()
    finally:
        shutil.rmtree(tmp)
    total = sum(f.stat().st_size for f in corpus.rglob("*") if f.is_file())
    print(f"seeds in {corpus}: {sum(1 for f in corpus.rglob('*') if f.is_file())} files, {total} bytes")


if __name__ == "__main__":
    main()
