//! The URDF of the configured leg and its TF transforms, both from one [`LinkTree`]
//! derived from the same DH table as the model.
//!
//! Each DH link `Rz(θ)·Tz(d)·Tx(a)·Rx(α)` becomes one URDF joint: its fixed part before
//! the motion (`Rz(q0)` for a revolute link, `Rz(θ)·Tz(q0)` for a prismatic one) goes into
//! the joint origin, the motion happens about/along the joint's z axis with sign S so
//! the URDF joint value is the *anatomical* value (0 = straight leg), and the rest of the
//! link (`Tz(d)·Tx(a)·Rx(α)` or `Tx(a)·Rx(α)`) is carried into the next joint's origin.
//! Fixed links mark the DH frames users ask for: `knee` (frame 4), `tibia_top` (frame 9)
//! and `foot` (frame 10). The root `pelvis` is REP 103 (x anterior, y left, z up).

use nalgebra::{IsometryMatrix3, Rotation3, Translation3, Vector3};
use urdf_rs::{
    Axis, Color, Geometry, Inertial, Joint as UJoint, JointLimit, JointType, Link, LinkName,
    Material, Pose, Robot, Vec3, Vec4, Visual,
};

use crate::model::dh::{rot_x, rot_z};
use crate::model::leg::pelvis_from_w;
use crate::model::{Anatomical, Joint, JointKind, JointLimits, Leg, Limit, Side, JOINT_COUNT};

/// Name of the generated robot.
pub const ROBOT_NAME: &str = "leg_9dof";
/// The URDF root link: REP 103 (x anterior, y left, z up) at the hip center.
pub const ROOT_LINK: &str = "pelvis";
const BONE: &str = "bone";
const ZERO_INERTIAL: &str = "\n    <inertial>\n      <origin xyz=\"0 0 0\" rpy=\"0 0 0\"/>\n      <mass value=\"0\"/>\n      <inertia ixx=\"0\" ixy=\"0\" ixz=\"0\" iyy=\"0\" iyz=\"0\" izz=\"0\"/>\n    </inertial>";

/// Why the URDF could not be made.
#[derive(Debug, thiserror::Error)]
pub enum UrdfError {
    /// The leg (side, segment lengths) is invalid.
    #[error("invalid leg: {0}")]
    Leg(#[from] crate::model::LegError),
    /// urdf-rs could not serialise the robot.
    #[error("URDF serialisation failed: {0}")]
    Write(String),
}

/// The child link each canonical joint moves.
fn child_link(joint: Joint) -> &'static str {
    match joint {
        Joint::BodyAlign => "body_align_link",
        Joint::HipFlexion => "hip_flexion_link",
        Joint::HipAdduction => "hip_adduction_link",
        Joint::HipRotation => "femur",
        Joint::KneeFlexion => "knee_flexion_link",
        Joint::KneeSliding => "knee_sliding_link",
        Joint::KneeVarus => "knee_varus_link",
        Joint::KneeMedial => "knee_medial_link",
        Joint::KneeGap => "knee_gap_link",
        Joint::KneeRotation => "tibia",
    }
}

/// Fixed frames inserted after a joint: (link name, fixed joint name).
fn marker_after(joint: Joint) -> Option<(&'static str, &'static str)> {
    match joint {
        Joint::HipRotation => Some(("knee", "knee_frame")),
        Joint::KneeGap => Some(("tibia_top", "tibia_top_frame")),
        Joint::KneeRotation => Some(("foot", "foot_frame")),
        _ => None,
    }
}

fn pose(t: &IsometryMatrix3<f64>) -> Pose {
    let (r, p, y) = t.rotation.euler_angles();
    let v = t.translation.vector;
    Pose {
        xyz: Vec3([v.x, v.y, v.z]),
        rpy: Vec3([r, p, y]),
    }
}

fn link(name: &str, visual: Vec<Visual>) -> Link {
    Link {
        name: name.to_owned(),
        inertial: Inertial::default(),
        visual,
        collision: Vec::new(),
    }
}

fn visual(origin: IsometryMatrix3<f64>, geometry: Geometry) -> Visual {
    Visual {
        name: None,
        origin: pose(&origin),
        geometry,
        material: Some(Material {
            name: BONE.to_owned(),
            color: None,
            texture: None,
        }),
    }
}

/// A cylinder from the link origin to `tip` (a bone shaft).
fn shaft(tip: Vector3<f64>, radius: f64) -> Visual {
    let rot = Rotation3::rotation_between(&Vector3::z(), &tip).unwrap_or_else(Rotation3::identity);
    visual(
        IsometryMatrix3::from_parts(Translation3::from(tip / 2.0), rot),
        Geometry::Cylinder {
            radius,
            length: tip.norm(),
        },
    )
}

/// How a URDF joint moves its child link relative to the joint origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Motion {
    /// No motion: the joint of a marker frame (`knee`, `tibia_top`, `foot`).
    Fixed,
    /// A rotation about the joint's z axis by `axis_sign` times the anatomical value of
    /// `joint` (the URDF axis is `0 0 axis_sign`).
    Revolute {
        /// The canonical joint whose anatomical value drives the rotation.
        joint: Joint,
        /// +1 or −1: the DH sign S of the joint (docs/model.md §4).
        axis_sign: f64,
        /// The joint's limit (rad), written into the URDF.
        limit: Limit,
    },
    /// A translation along the joint's z axis by `axis_sign` times the anatomical value
    /// of `joint`.
    Prismatic {
        /// The canonical joint whose anatomical value drives the translation.
        joint: Joint,
        /// +1 or −1: the DH sign S of the joint (docs/model.md §4).
        axis_sign: f64,
        /// The joint's limit (m), written into the URDF.
        limit: Limit,
    },
}

impl Motion {
    /// The canonical joint whose value drives this motion (`None` when fixed).
    pub fn joint(&self) -> Option<Joint> {
        match *self {
            Motion::Fixed => None,
            Motion::Revolute { joint, .. } | Motion::Prismatic { joint, .. } => Some(joint),
        }
    }
}

/// One URDF joint: the child link's pose in the parent link is `origin · motion(value)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UrdfJoint {
    /// The URDF joint name (the canonical joint name for a moving joint).
    pub name: &'static str,
    /// The parent link.
    pub parent: &'static str,
    /// The child link.
    pub child: &'static str,
    /// The fixed pose of the joint frame in the parent link (m, rad).
    pub origin: IsometryMatrix3<f64>,
    /// How the child moves relative to the joint frame.
    pub motion: Motion,
}

impl UrdfJoint {
    /// The child link's pose in the parent link for the anatomical joint values `anat`
    /// (a fixed joint ignores them).
    #[inline]
    pub fn transform(&self, anat: &Anatomical) -> IsometryMatrix3<f64> {
        match self.motion {
            Motion::Fixed => self.origin,
            Motion::Revolute {
                joint, axis_sign, ..
            } => self.origin * rot_z(axis_sign * anat.get(joint)),
            Motion::Prismatic {
                joint, axis_sign, ..
            } => self.origin * Translation3::new(0.0, 0.0, axis_sign * anat.get(joint)),
        }
    }
}

/// The URDF link tree of one leg, built once: the single list of joints from which both
/// the URDF text and the TF transforms (as robot_state_publisher would publish them) come.
///
/// Joints are in URDF order (each joint's parent appears before it), rooted at
/// [`ROOT_LINK`]. The moving joints are the ten canonical ones, in DH order.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkTree {
    side: Side,
    femur_length: f64,
    tibia_length: f64,
    joints: Vec<UrdfJoint>,
}

impl LinkTree {
    /// The tree of `leg`, with `limits` on its moving joints.
    pub fn new(leg: &Leg, limits: &JointLimits) -> Self {
        let side = leg.side();

        let mut joints = Vec::with_capacity(JOINT_COUNT + 3);
        let mut parent = ROOT_LINK;
        // Pose of DH frame i−1 in the current parent link, still to be applied.
        let mut pending = pelvis_from_w();

        // Each DH link A(q) = Rz(θ)·Tz(d)·Tx(a)·Rx(α) becomes a joint origin (the link's
        // part before the motion, at the straight leg), the motion about or along z by
        // S·anat, and the part after it, which goes into the next origin.
        for ((joint, dh), row) in Joint::ALL.iter().zip(leg.links()).zip(&leg.table().rows) {
            let limit = limits.get(*joint);
            let (before, after, motion) = match dh.kind {
                JointKind::Revolute => (
                    IsometryMatrix3::from_parts(Translation3::identity(), rot_z(row.q0)),
                    IsometryMatrix3::from_parts(
                        Translation3::new(0.0, 0.0, dh.d),
                        Rotation3::identity(),
                    ) * IsometryMatrix3::from_parts(
                        Translation3::new(dh.a, 0.0, 0.0),
                        rot_x(dh.alpha),
                    ),
                    Motion::Revolute {
                        joint: *joint,
                        axis_sign: row.sign,
                        limit,
                    },
                ),
                JointKind::Prismatic => (
                    IsometryMatrix3::from_parts(
                        Translation3::new(0.0, 0.0, row.q0),
                        rot_z(dh.theta),
                    ),
                    IsometryMatrix3::from_parts(Translation3::new(dh.a, 0.0, 0.0), rot_x(dh.alpha)),
                    Motion::Prismatic {
                        joint: *joint,
                        axis_sign: row.sign,
                        limit,
                    },
                ),
            };
            // `pending` starts as the pelvis → W offset, the same for both sides: W keeps
            // its physical axes, and the left leg's chain is its own table inside it.
            let child = child_link(*joint);
            joints.push(UrdfJoint {
                name: joint.name(),
                parent,
                child,
                origin: pending * before,
                motion,
            });
            pending = after;
            parent = child;

            if let Some((marker, name)) = marker_after(*joint) {
                joints.push(UrdfJoint {
                    name,
                    parent,
                    child: marker,
                    origin: pending,
                    motion: Motion::Fixed,
                });
                parent = marker;
                pending = IsometryMatrix3::identity();
            }
        }
        Self {
            side,
            femur_length: leg.femur_length(),
            tibia_length: leg.tibia_length(),
            joints,
        }
    }

    /// Which leg the tree is of.
    pub fn side(&self) -> Side {
        self.side
    }

    /// Every joint, fixed and moving, in URDF order.
    pub fn joints(&self) -> &[UrdfJoint] {
        &self.joints
    }

    /// (parent, child, child's pose in parent) of every fixed joint: what
    /// robot_state_publisher sends on `/tf_static`.
    pub fn fixed(&self) -> impl Iterator<Item = (&str, &str, IsometryMatrix3<f64>)> + '_ {
        self.joints
            .iter()
            .filter(|j| matches!(j.motion, Motion::Fixed))
            .map(|j| (j.parent, j.child, j.origin))
    }

    /// Calls `f(parent, child, child's pose in parent)` for every moving joint at the
    /// anatomical values `anat`, in DH order: what robot_state_publisher sends on `/tf`.
    pub fn moving(&self, anat: &Anatomical, mut f: impl FnMut(&str, &str, &IsometryMatrix3<f64>)) {
        for j in self
            .joints
            .iter()
            .filter(|j| !matches!(j.motion, Motion::Fixed))
        {
            f(j.parent, j.child, &j.transform(anat));
        }
    }

    /// The URDF text of this tree, with a header saying where it came from.
    ///
    /// Read back by urdf-rs, the default patient's URDF has the ten canonical joints as
    /// its moving joints, in DH order, and `knee_flexion` carries the configured limit, the
    /// default range of docs/model.md §10, −5° … 140°:
    ///
    /// ```
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// use leg_dh::model::{Joint, JOINT_NAMES};
    /// use leg_dh::params::LegConfig;
    /// use leg_dh::urdf::LinkTree;
    /// use urdf_rs::JointType;
    ///
    /// let config = LegConfig::builtin();
    /// let text = LinkTree::new(&config.leg()?, &config.limits).urdf()?;
    /// let robot = urdf_rs::read_from_string(&text)?;
    ///
    /// let moving: Vec<_> = robot
    ///     .joints
    ///     .iter()
    ///     .filter(|j| !matches!(j.joint_type, JointType::Fixed))
    ///     .collect();
    /// let names: Vec<&str> = moving.iter().map(|j| j.name.as_str()).collect();
    /// assert_eq!(names, JOINT_NAMES);
    /// // Link 1, body_align, is prismatic (docs/model.md §3.1).
    /// assert!(matches!(moving[0].joint_type, JointType::Prismatic));
    ///
    /// let knee = moving.iter().find(|j| j.name == "knee_flexion").ok_or("no knee_flexion")?;
    /// assert!(matches!(knee.joint_type, JointType::Revolute));
    /// assert!((knee.limit.lower - (-5f64).to_radians()).abs() < 1e-9);
    /// assert!((knee.limit.upper - 140f64.to_radians()).abs() < 1e-9);
    /// let configured = config.limits.get(Joint::KneeFlexion);
    /// assert_eq!((knee.limit.lower, knee.limit.upper), (configured.lower, configured.upper));
    /// # Ok(())
    /// # }
    /// ```
    pub fn urdf(&self) -> Result<String, UrdfError> {
        let body =
            urdf_rs::write_to_string(&self.robot()).map_err(|e| UrdfError::Write(e.to_string()))?;
        // urdf-rs always writes an <inertial>; a massless one says nothing, and on the root
        // link it makes KDL (robot_state_publisher) warn. The model is kinematic only.
        let body = body.replace(ZERO_INERTIAL, "");
        Ok(format!(
            "<?xml version=\"1.0\"?>\n<!-- Generated by `leg_dh urdf` from the DH model: {} leg, \
             femur {} m, tibia {} m. Joint values are anatomical (0 = straight leg). Do not edit. -->\n{body}\n",
            self.side.name(),
            self.femur_length,
            self.tibia_length
        ))
    }

    /// The URDF robot of this tree.
    pub fn robot(&self) -> Robot {
        let mut links = vec![link(
            ROOT_LINK,
            vec![visual(
                IsometryMatrix3::identity(),
                Geometry::Sphere { radius: 0.025 },
            )],
        )];
        links.extend(
            self.joints
                .iter()
                .map(|j| link(j.child, self.visuals(j.child))),
        );
        Robot {
            name: ROBOT_NAME.to_owned(),
            version: None,
            links,
            joints: self.joints.iter().map(urdf_joint).collect(),
            materials: vec![Material {
                name: BONE.to_owned(),
                color: Some(Color {
                    rgba: Vec4([0.89, 0.85, 0.79, 1.0]),
                }),
                texture: None,
            }],
        }
    }

    /// What a link looks like (the root's sphere is added by [`LinkTree::robot`]).
    fn visuals(&self, link: &str) -> Vec<Visual> {
        match link {
            // The bone shafts run from the link origin to the next joint.
            "femur" | "tibia" => self
                .joints
                .iter()
                .filter(|j| j.parent == link)
                .map(|j| shaft(j.origin.translation.vector, 0.018))
                .collect(),
            "knee" => vec![visual(
                IsometryMatrix3::identity(),
                Geometry::Sphere { radius: 0.03 },
            )],
            "foot" => vec![visual(
                // The foot points anterior (−y of DH frame 10) with the sole below (+z).
                IsometryMatrix3::translation(0.0, -0.06, 0.06),
                Geometry::Box {
                    size: Vec3([0.09, 0.24, 0.03]),
                },
            )],
            _ => Vec::new(),
        }
    }
}

fn urdf_joint(j: &UrdfJoint) -> UJoint {
    let (joint_type, axis, limit) = match j.motion {
        Motion::Fixed => (JointType::Fixed, Axis::default(), JointLimit::default()),
        Motion::Revolute {
            axis_sign, limit, ..
        } => (JointType::Revolute, z_axis(axis_sign), urdf_limit(limit)),
        Motion::Prismatic {
            axis_sign, limit, ..
        } => (JointType::Prismatic, z_axis(axis_sign), urdf_limit(limit)),
    };
    UJoint {
        name: j.name.to_owned(),
        joint_type,
        origin: pose(&j.origin),
        parent: LinkName {
            link: j.parent.to_owned(),
        },
        child: LinkName {
            link: j.child.to_owned(),
        },
        axis,
        limit,
        calibration: None,
        dynamics: None,
        mimic: None,
        safety_controller: None,
    }
}

fn z_axis(sign: f64) -> Axis {
    Axis {
        xyz: Vec3([0.0, 0.0, sign]),
    }
}

/// A human leg has no motor: effort and velocity are 0 (URDF requires them).
fn urdf_limit(limit: Limit) -> JointLimit {
    JointLimit {
        lower: limit.lower,
        upper: limit.upper,
        ..JointLimit::default()
    }
}
