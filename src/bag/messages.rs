//! The ROS 2 messages this crate reads and writes, as plain structs (no nalgebra, no
//! MCAP) so the bag code and a future ROS node share them, with their CDR layout and
//! their `.msg` definitions.

use super::cdr::{CdrError, CdrReader, CdrWriter};

/// A ROS 2 message type: its name, its full definition and its CDR layout.
pub trait RosMessage: Sized {
    /// The type name as rosbag2 stores it, e.g. `geometry_msgs/msg/PoseStamped`.
    const TYPE_NAME: &'static str;

    /// The complete `ros2msg` definition as rosbag2 writes it into an MCAP schema: the
    /// type's own `.msg` text, then every dependency (depth first, each type once, in
    /// name order per level) preceded by a line of 80 `=` and `MSG: pkg/Type`.
    fn definition() -> String;

    fn write_cdr(&self, w: &mut CdrWriter);

    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError>;

    /// The message serialised, encapsulation header included.
    fn to_cdr(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        self.write_cdr(&mut w);
        w.into_bytes()
    }

    fn from_cdr(bytes: &[u8]) -> Result<Self, CdrError> {
        Self::read_cdr(&mut CdrReader::new(bytes)?)
    }
}

/// `std_msgs/msg/Header` with its `builtin_interfaces/msg/Time` stamp flattened.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Header {
    pub stamp_sec: i32,
    /// In [0, 1e9).
    pub stamp_nanosec: u32,
    pub frame_id: String,
}

impl Header {
    /// A header stamped `ns` nanoseconds since the epoch (negative times split as ROS
    /// does: -1.7 s is sec −2, nanosec 3e8). Seconds saturate at the `i32` range.
    pub fn from_nanos(ns: i64, frame_id: impl Into<String>) -> Self {
        let sec = ns.div_euclid(1_000_000_000);
        let nanosec = ns.rem_euclid(1_000_000_000) as u32;
        Self {
            stamp_sec: sec.clamp(i32::MIN as i64, i32::MAX as i64) as i32,
            stamp_nanosec: nanosec,
            frame_id: frame_id.into(),
        }
    }

    /// The stamp in nanoseconds since the epoch (an out-of-range nanosec is kept as is).
    pub fn stamp_ns(&self) -> i64 {
        self.stamp_sec as i64 * 1_000_000_000 + self.stamp_nanosec as i64
    }

    fn write(&self, w: &mut CdrWriter) {
        w.i32(self.stamp_sec);
        w.u32(self.stamp_nanosec);
        w.string(&self.frame_id);
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            stamp_sec: r.i32("header.stamp.sec")?,
            stamp_nanosec: r.u32("header.stamp.nanosec")?,
            frame_id: r.string("header.frame_id")?,
        })
    }
}

/// `geometry_msgs/msg/PoseStamped`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PoseStamped {
    pub header: Header,
    pub position: [f64; 3],
    /// Quaternion x, y, z, w (ROS order).
    pub orientation: [f64; 4],
}

impl RosMessage for PoseStamped {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/PoseStamped";

    fn definition() -> String {
        full_definition(
            msg::POSE_STAMPED,
            &[
                ("geometry_msgs/Pose", msg::POSE),
                ("geometry_msgs/Point", msg::POINT),
                ("geometry_msgs/Quaternion", msg::QUATERNION),
                ("std_msgs/Header", msg::HEADER),
                ("builtin_interfaces/Time", msg::TIME),
            ],
        )
    }

    fn write_cdr(&self, w: &mut CdrWriter) {
        self.header.write(w);
        for v in self.position.iter().chain(&self.orientation) {
            w.f64(*v);
        }
    }

    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let header = Header::read(r)?;
        let mut position = [0.0; 3];
        for v in &mut position {
            *v = r.f64("pose.position")?;
        }
        let mut orientation = [0.0; 4];
        for v in &mut orientation {
            *v = r.f64("pose.orientation")?;
        }
        Ok(Self {
            header,
            position,
            orientation,
        })
    }
}

/// `geometry_msgs/msg/PointStamped`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PointStamped {
    pub header: Header,
    pub point: [f64; 3],
}

impl RosMessage for PointStamped {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/PointStamped";

    fn definition() -> String {
        full_definition(
            msg::POINT_STAMPED,
            &[
                ("geometry_msgs/Point", msg::POINT),
                ("std_msgs/Header", msg::HEADER),
                ("builtin_interfaces/Time", msg::TIME),
            ],
        )
    }

    fn write_cdr(&self, w: &mut CdrWriter) {
        self.header.write(w);
        for v in &self.point {
            w.f64(*v);
        }
    }

    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let header = Header::read(r)?;
        let mut point = [0.0; 3];
        for v in &mut point {
            *v = r.f64("point")?;
        }
        Ok(Self { header, point })
    }
}

/// `sensor_msgs/msg/JointState`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}

impl RosMessage for JointState {
    const TYPE_NAME: &'static str = "sensor_msgs/msg/JointState";

    fn definition() -> String {
        full_definition(
            msg::JOINT_STATE,
            &[
                ("std_msgs/Header", msg::HEADER),
                ("builtin_interfaces/Time", msg::TIME),
            ],
        )
    }

    fn write_cdr(&self, w: &mut CdrWriter) {
        self.header.write(w);
        w.string_seq(&self.name);
        w.f64_seq(&self.position);
        w.f64_seq(&self.velocity);
        w.f64_seq(&self.effort);
    }

    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            header: Header::read(r)?,
            name: r.string_seq("name")?,
            position: r.f64_seq("position")?,
            velocity: r.f64_seq("velocity")?,
            effort: r.f64_seq("effort")?,
        })
    }
}

/// rosbag2's concatenation (`LocalMessageDefinitionSource::get_full_text`): `deps` must
/// already be in its order (depth first, sorted names per level, each once).
fn full_definition(root: &str, deps: &[(&str, &str)]) -> String {
    let mut out = String::from(root);
    for (name, text) in deps {
        out.push('\n');
        out.push_str(&"=".repeat(80));
        out.push_str("\nMSG: ");
        out.push_str(name);
        out.push('\n');
        out.push_str(text);
    }
    out
}

/// The `.msg` files as installed by ROS 2 (common_interfaces, rcl_interfaces, rolling).
/// Readers never parse these: decoding follows the type name.
mod msg {
    pub const POSE_STAMPED: &str = "\
# A Pose with reference coordinate frame and timestamp

std_msgs/Header header
Pose pose
";

    pub const POINT_STAMPED: &str = "\
# This represents a Point with reference coordinate frame and timestamp

std_msgs/Header header
Point point
";

    pub const POSE: &str = "\
# A representation of pose in free space, composed of position and orientation.

Point position
Quaternion orientation
";

    pub const POINT: &str = "\
# This contains the position of a point in free space
float64 x
float64 y
float64 z
";

    pub const QUATERNION: &str = "\
# This represents an orientation in free space in quaternion form.

float64 x 0
float64 y 0
float64 z 0
float64 w 1
";

    pub const HEADER: &str = "\
# Standard metadata for higher-level stamped data types.
# This is generally used to communicate timestamped data
# in a particular coordinate frame.

# Two-integer timestamp that is expressed as seconds and nanoseconds.
builtin_interfaces/Time stamp

# Transform frame with which this data is associated.
string frame_id
";

    pub const TIME: &str = "\
# This message communicates ROS Time defined here:
# https://design.ros2.org/articles/clock_and_time.html

# The seconds component, valid over all int32 values.
int32 sec

# The nanoseconds component, valid in the range [0, 1e9).
uint32 nanosec
";

    pub const JOINT_STATE: &str = "\
# This is a message that holds data to describe the state of a set of torque controlled joints.
#
# The state of each joint (revolute or prismatic) is defined by:
#  * the position of the joint (rad or m),
#  * the velocity of the joint (rad/s or m/s) and
#  * the effort that is applied in the joint (Nm or N).
#
# Each joint is uniquely identified by its name
# The header specifies the time at which the joint states were recorded. All the joint states
# in one message have to be recorded at the same time.
#
# This message consists of a multiple arrays, one for each part of the joint state.
# The goal is to make each of the fields optional. When e.g. your joints have no
# effort associated with them, you can leave the effort array empty.
#
# All arrays in this message should have the same size, or be empty.
# This is the only way to uniquely associate the joint name with the correct
# states.

std_msgs/Header header

string[] name
float64[] position
float64[] velocity
float64[] effort
";
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_stamps_split_like_ros() {
        let h = Header::from_nanos(-1_700_000_000, "f");
        assert_eq!((h.stamp_sec, h.stamp_nanosec), (-2, 300_000_000));
        assert_eq!(h.stamp_ns(), -1_700_000_000);
        let h = Header::from_nanos(1_700_000_000_123_456_789, "f");
        assert_eq!((h.stamp_sec, h.stamp_nanosec), (1_700_000_000, 123_456_789));
    }

    #[test]
    fn joint_state_round_trips() {
        let m = JointState {
            header: Header::from_nanos(5, "x"),
            name: vec!["a".into(), "bc".into()],
            position: vec![1.0, 2.0],
            velocity: vec![],
            effort: vec![3.0],
        };
        assert_eq!(JointState::from_cdr(&m.to_cdr()).unwrap(), m);
    }

    #[test]
    fn definitions_follow_rosbag2() {
        let d = PoseStamped::definition();
        let sep = "=".repeat(80);
        assert!(d.starts_with("# A Pose with reference"));
        let msgs: Vec<&str> = d.lines().filter(|l| l.starts_with("MSG: ")).collect();
        assert_eq!(
            msgs,
            [
                "MSG: geometry_msgs/Pose",
                "MSG: geometry_msgs/Point",
                "MSG: geometry_msgs/Quaternion",
                "MSG: std_msgs/Header",
                "MSG: builtin_interfaces/Time"
            ]
        );
        assert_eq!(d.lines().filter(|l| *l == sep).count(), 5);
        assert!(d.contains(&format!("Pose pose\n\n{sep}\nMSG: geometry_msgs/Pose\n")));
    }
}
