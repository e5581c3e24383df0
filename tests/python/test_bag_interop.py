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


def rewrite_compressed(src, dst, compression):
    """Copy every record of `src` into `dst` with the Python `mcap` writer, chunks compressed."""
    from mcap.writer import Writer as McapWriter

    count = 0
    with open(src, "rb") as f, open(dst, "wb") as out:
        reader = make_reader(f)
        summary = reader.get_summary()
        writer = McapWriter(out, compression=compression, chunk_size=256 * 1024)
        writer.start(profile="ros2", library="test_bag_interop")
        schema_ids = {sid: writer.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()}
        channel_ids = {
            cid: writer.register_channel(c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0), c.metadata)
            for cid, c in summary.channels.items()
        }
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            writer.add_message(channel_ids[channel.id], message.log_time, message.data, message.publish_time,
                               message.sequence)
            count += 1
        writer.finish()
    return count


def test_zstd_and_lz4_chunked_bags_replay_identically(leg_dh_bin, tmp_path):
    """MCAP's two chunk compressions, written by the Python `mcap` library (rosbag2's
    zstd presets write the same records), replay row for row like the plain bag."""
    from mcap.writer import CompressionType

    bag = tmp_path / "session.mcap"
    subprocess.run([leg_dh_bin, "simulate", "--out", str(bag), "--duration", "20", "--seed", "5"],
                   check=True, capture_output=True, timeout=300)
    config = tmp_path / "session.yaml"
    ours = replay(leg_dh_bin, bag, config, tmp_path / "plain")
    assert len(ours) == 2400
    for name, compression in [("zstd", CompressionType.ZSTD), ("lz4", CompressionType.LZ4)]:
        copy = tmp_path / f"session_{name}.mcap"
        n = rewrite_compressed(bag, copy, compression)
        assert n > 3 * 2400
        with open(copy, "rb") as f:
            chunks = make_reader(f).get_summary().chunk_indexes
        assert chunks and all(c.compression == name for c in chunks)
        assert copy.stat().st_size < bag.stat().st_size
        theirs = replay(leg_dh_bin, copy, config, tmp_path / name)
        assert ours == theirs
