//! The pure leg model: DH chain, joints, FK, Jacobian, limits. No I/O, no ROS, and no
//! heap allocation on the kinematic paths.

pub mod coupling;
pub mod dh;
pub mod jacobian;
pub mod joints;
pub mod leg;
pub mod limits;
pub mod table;

pub use coupling::{KneeCoupling, SlidingCurve};
pub use dh::{DhLink, JointKind};
pub use jacobian::Jacobian;
pub use joints::{Anatomical, DhVariables, Joint, JOINT_COUNT, JOINT_NAMES};
pub use leg::{pelvis_from_w, Frame, Leg, LegError, LegFrames};
pub use limits::{JointError, JointLimits, Limit, Procedure};
pub use table::{LegTable, Row, Side};
