"""A bag written by an independent writer replays to the same results.

The simulator's bag is read back with `mcap` with `mcap-ros2-support`'s decoder (not our reader), its tracking
messages rewritten by `rosbags` into a rosbag2 directory (MCAP storage, rosbags' own
CDR serialiser and message definitions), and both bags are replayed by `leg_dh replay`:
every CSV row must match.
"""

import csv
import subprocess

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

TOPICS = ["/tracking/pelvis", "/tracking/femur", "/tracking/tibia"]


def rewrite_with_rosbags(src, dst):
    typestore = get_typestore(Stores.ROS2_KILTED)
    PoseStamped = typestore.types["geometry_msgs/msg/PoseStamped"]
    Header = typestore.types["std_msgs/msg/Header"]
    Time = typestore.types["builtin_interfaces/msg/Time"]
    Pose = typestore.types["geometry_msgs/msg/Pose"]
    Point = typestore.types["geometry_msgs/msg/Point"]
    Quaternion = typestore.types["geometry_msgs/msg/Quaternion"]
    count = 0
    with Writer(dst, version=9, storage_plugin=StoragePlugin.MCAP) as writer, open(src, "rb") as f:
        conns = {t: writer.add_connection(t, PoseStamped.__msgtype__, typestore=typestore) for t in TOPICS}
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, message, r in reader.iter_decoded_messages(topics=TOPICS):
            msg = PoseStamped(
                header=Header(stamp=Time(sec=r.header.stamp.sec, nanosec=r.header.stamp.nanosec),
                              frame_id=r.header.frame_id),
                pose=Pose(
                    position=Point(x=r.pose.position.x, y=r.pose.position.y, z=r.pose.position.z),
                    orientation=Quaternion(x=r.pose.orientation.x, y=r.pose.orientation.y,
                                           z=r.pose.orientation.z, w=r.pose.orientation.w),
                ),
            )
            writer.write(conns[channel.topic], message.log_time, typestore.serialize_cdr(msg, PoseStamped.__msgtype__))
            count += 1
    return count


def replay(binary, bag, config, out):
    subprocess.run([binary, "replay", str(bag), "--config", str(config), "--out", str(out), "--no-plots"],
                   check=True, capture_output=True, text=True, timeout=300)
    with open(out / "errors.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_rosbags_written_bag_replays_identically(leg_dh_bin, tmp_path):
    bag = tmp_path / "session.mcap"
    subprocess.run([leg_dh_bin, "simulate", "--out", str(bag), "--duration", "20", "--seed", "3"],
                   check=True, capture_output=True, timeout=300)
    config = tmp_path / "session.yaml"
    rosbag2_dir = tmp_path / "rosbags_copy"
    n = rewrite_with_rosbags(bag, rosbag2_dir)
    assert n == 3 * 2400
    ours = replay(leg_dh_bin, bag, config, tmp_path / "a")
    theirs = replay(leg_dh_bin, rosbag2_dir, config, tmp_path / "b")
    assert len(ours) == len(theirs) == 2400
    for a, b in zip(ours, theirs):
        assert a == b
