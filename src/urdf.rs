//! The URDF of the configured leg, derived from the same DH table as the model.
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

use crate::config::LegConfig;
use crate::model::dh::{rot_x, rot_z};
use crate::model::joints::{ANATOMICAL_SIGN, STRAIGHT_LEG_DH};
use crate::model::leg::{mirror, pelvis_from_w};
use crate::model::{Joint, JointKind, Side};

/// Name of the generated robot.
pub const ROBOT_NAME: &str = "leg_9dof";
const BONE: &str = "bone";
const ZERO_INERTIAL: &str = "\n    <inertial>\n      <origin xyz=\"0 0 0\" rpy=\"0 0 0\"/>\n      <mass value=\"0\"/>\n      <inertia ixx=\"0\" ixy=\"0\" ixz=\"0\" iyy=\"0\" iyz=\"0\" izz=\"0\"/>\n    </inertial>";

#[derive(Debug, thiserror::Error)]
pub enum UrdfError {
    #[error("invalid leg: {0}")]
    Leg(#[from] crate::model::LegError),
    #[error("URDF serialisation failed: {0}")]
    Write(String),
}

/// The child link each canonical joint moves.
fn child_link(joint: Joint) -> String {
    match joint {
        Joint::HipRotation => "femur".to_owned(),
        Joint::KneeRotation => "tibia".to_owned(),
        j => format!("{}_link", j.name()),
    }
}

/// Fixed frames inserted after a joint: (after joint, link name).
fn marker_after(joint: Joint) -> Option<&'static str> {
    match joint {
        Joint::HipRotation => Some("knee"),
        Joint::KneeGap => Some("tibia_top"),
        Joint::KneeRotation => Some("foot"),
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

fn fixed_joint(parent: &str, child: &str, origin: &IsometryMatrix3<f64>) -> UJoint {
    UJoint {
        name: format!("{child}_frame"),
        joint_type: JointType::Fixed,
        origin: pose(origin),
        parent: LinkName {
            link: parent.to_owned(),
        },
        child: LinkName {
            link: child.to_owned(),
        },
        axis: Axis::default(),
        limit: JointLimit::default(),
        calibration: None,
        dynamics: None,
        mimic: None,
        safety_controller: None,
    }
}

/// The URDF robot of a configured leg.
pub fn robot(config: &LegConfig) -> Result<Robot, UrdfError> {
    let leg = config.leg()?;
    let side = leg.side();
    let oriented = |t: IsometryMatrix3<f64>| match side {
        Side::Right => t,
        Side::Left => mirror(&t),
    };
    // A mirrored revolute joint turns the other way about z (M·Rz(θ)·M = Rz(−θ)).
    let revolute_mirror = match side {
        Side::Right => 1.0,
        Side::Left => -1.0,
    };

    let mut links = vec![link(
        "pelvis",
        vec![visual(
            IsometryMatrix3::identity(),
            Geometry::Sphere { radius: 0.025 },
        )],
    )];
    let mut joints = Vec::new();
    let mut parent = "pelvis".to_owned();
    // Pose of DH frame i−1 in the current parent link, still to be applied.
    let mut pending = pelvis_from_w();

    for (joint, dh) in Joint::ALL.iter().zip(leg.links()) {
        let i = joint.index();
        let (before, after, axis_sign) = match dh.kind {
            JointKind::Revolute => (
                IsometryMatrix3::from_parts(Translation3::identity(), rot_z(STRAIGHT_LEG_DH[i])),
                IsometryMatrix3::from_parts(
                    Translation3::new(0.0, 0.0, dh.d),
                    Rotation3::identity(),
                ) * IsometryMatrix3::from_parts(Translation3::new(dh.a, 0.0, 0.0), rot_x(dh.alpha)),
                ANATOMICAL_SIGN[i] * revolute_mirror,
            ),
            JointKind::Prismatic => (
                IsometryMatrix3::from_parts(
                    Translation3::new(0.0, 0.0, STRAIGHT_LEG_DH[i]),
                    rot_z(dh.theta),
                ),
                IsometryMatrix3::from_parts(Translation3::new(dh.a, 0.0, 0.0), rot_x(dh.alpha)),
                ANATOMICAL_SIGN[i],
            ),
        };
        // `pending` starts as the pelvis → W offset, which is not mirrored: W keeps its
        // physical axes for both sides and only the DH chain inside it is.
        let origin = pending * oriented(before);
        let limit = config.limits.get(*joint);
        let child = child_link(*joint);
        joints.push(UJoint {
            name: joint.name().to_owned(),
            joint_type: match dh.kind {
                JointKind::Revolute => JointType::Revolute,
                JointKind::Prismatic => JointType::Prismatic,
            },
            origin: pose(&origin),
            parent: LinkName {
                link: parent.clone(),
            },
            child: LinkName {
                link: child.clone(),
            },
            axis: Axis {
                xyz: Vec3([0.0, 0.0, axis_sign]),
            },
            // A human leg has no motor: effort and velocity are 0 (URDF requires them).
            limit: JointLimit {
                lower: limit.lower,
                upper: limit.upper,
                ..JointLimit::default()
            },
            calibration: None,
            dynamics: None,
            mimic: None,
            safety_controller: None,
        });
        pending = oriented(after);
        let mut shafts = Vec::new();
        if matches!(joint, Joint::HipRotation | Joint::KneeRotation) {
            shafts.push(shaft(pending.translation.vector, 0.018));
        }
        links.push(link(&child, shafts));
        parent = child;

        if let Some(marker) = marker_after(*joint) {
            joints.push(fixed_joint(&parent, marker, &pending));
            let marker_visual = match marker {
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
            };
            links.push(link(marker, marker_visual));
            parent = marker.to_owned();
            pending = IsometryMatrix3::identity();
        }
    }

    Ok(Robot {
        name: ROBOT_NAME.to_owned(),
        version: None,
        links,
        joints,
        materials: vec![Material {
            name: BONE.to_owned(),
            color: Some(Color {
                rgba: Vec4([0.89, 0.85, 0.79, 1.0]),
            }),
            texture: None,
        }],
    })
}

/// The URDF text of a configured leg, with a header saying where it came from.
pub fn to_string(config: &LegConfig) -> Result<String, UrdfError> {
    let robot = robot(config)?;
    let body = urdf_rs::write_to_string(&robot).map_err(|e| UrdfError::Write(e.to_string()))?;
    // urdf-rs always writes an <inertial>; a massless one says nothing, and on the root
    // link it makes KDL (robot_state_publisher) warn. The model is kinematic only.
    let body = body.replace(ZERO_INERTIAL, "");
    Ok(format!(
        "<?xml version=\"1.0\"?>\n<!-- Generated by `leg_dh urdf` from the DH model: {} leg, \
         femur {} m, tibia {} m. Joint values are anatomical (0 = straight leg). Do not edit. -->\n{body}\n",
        config.side.name(),
        config.femur_length,
        config.tibia_length
    ))
}
