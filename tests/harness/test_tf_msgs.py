"""tf2_msgs for rclpy (built by launch_scripts/setup_ros.sh from msg/tf2_msgs): rclpy's CDR
of a TFMessage is byte for byte the one the Rust struct writes, alignment padding aside:
rclpy leaves padding bytes unwritten (they held leftovers of other strings when tried),
the Rust side writes zeros, and readers skip them.

tf_message.cdr.hex holds those bytes; src/msgs/tests.rs checks them against the Rust
struct and a layout written out by hand. Serialization only: nothing here speaks DDS.
"""

from pathlib import Path

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Quaternion, Transform, TransformStamped, Vector3
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Header
from tf2_msgs.msg import TFMessage

FIXTURE = Path(__file__).resolve().parent / "tf_message.cdr.hex"


def fixture_bytes():
    lines = [l for l in FIXTURE.read_text().splitlines() if not l.lstrip().startswith("#")]
    return bytes.fromhex("".join(lines))


def padding(data):
    """Offsets of the alignment padding in a little-endian TFMessage (with its 4-byte
    encapsulation header; alignment counts from the byte after it)."""
    pads = []
    at = 4

    def align(n):
        nonlocal at
        while (at - 4) % n:
            pads.append(at)
            at += 1

    def u32():
        nonlocal at
        align(4)
        at += 4
        return int.from_bytes(data[at - 4:at], "little")

    for _ in range(u32()):
        u32()  # stamp.sec
        u32()  # stamp.nanosec
        for _string in ("frame_id", "child_frame_id"):
            length = u32()
            at += length
        align(8)
        at += 7 * 8  # translation, rotation
    assert at == len(data), (at, len(data))
    return pads


def sample():
    def tf(frame, child, t, q):
        return TransformStamped(
            header=Header(stamp=Time(sec=7, nanosec=500), frame_id=frame),
            child_frame_id=child,
            transform=Transform(
                translation=Vector3(x=t[0], y=t[1], z=t[2]),
                rotation=Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]),
            ),
        )

    return TFMessage(transforms=[
        tf("world", "pelvis", (0.5, -1.25, 2.0), (0.0, 0.0, 0.6, 0.8)),
        tf("pelvis", "knee", (0.0, 0.0, -0.25), (0.0, 0.0, 0.0, 1.0)),
    ])


def test_rclpy_tf_message_bytes_equal_the_rust_ones():
    want = fixture_bytes()
    got = serialize_message(sample())
    assert len(want) == 188 and len(got) == len(want)
    pads = set(padding(want))
    assert len(pads) == 11 and all(want[i] == 0 for i in pads)
    diff = [i for i in range(len(want)) if got[i] != want[i] and i not in pads]
    assert diff == [], f"rclpy and Rust differ at bytes {diff}:\n{got.hex()}\n{want.hex()}"
    assert deserialize_message(want, TFMessage) == sample()


def test_tf_message_is_the_ros_type():
    # The DDS type name peers match on: tf2_msgs::msg::dds_::TFMessage_.
    assert TFMessage.__module__.startswith("tf2_msgs.msg")
    assert TFMessage.get_fields_and_field_types() == {
        "transforms": "sequence<geometry_msgs/TransformStamped>"
    }
