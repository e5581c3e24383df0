//! The installed `.msg` definitions of the standard types that go into bags, and
//! rosbag2's way of concatenating them into an MCAP schema.

use super::common::{JointState, PointStamped, PoseStamped};
use super::RosMessage;

/// A message type whose full definition the crate can write into a bag's schema.
pub trait Definition: RosMessage {
    /// The complete `ros2msg` definition as rosbag2 writes it into an MCAP schema: the
    /// type's own `.msg` text, then every dependency (depth first, each type once, in
    /// name order per level) preceded by a line of 80 `=` and `MSG: pkg/Type`.
    fn definition() -> String;
}

impl Definition for PoseStamped {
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
}

impl Definition for PointStamped {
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
}

impl Definition for JointState {
    fn definition() -> String {
        full_definition(
            msg::JOINT_STATE,
            &[
                ("std_msgs/Header", msg::HEADER),
                ("builtin_interfaces/Time", msg::TIME),
            ],
        )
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
