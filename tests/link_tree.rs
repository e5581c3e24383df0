//! The URDF link tree's transforms (what robot_state_publisher would put on `/tf` and
//! `/tf_static`) against the model's own DH forward kinematics, and against the URDF
//! text it generates, read back by `urdf-rs`.

use std::collections::BTreeMap;

use nalgebra::{IsometryMatrix3, Rotation3, Translation3, Vector3};
use proptest::prelude::*;

use leg_dh::model::leg::{FOOT_FRAME, KNEE_FRAME, TIBIA_TOP_FRAME};
use leg_dh::model::{pelvis_from_w, Anatomical, Joint, JointKind, Leg, Side, JOINT_COUNT};
use leg_dh::params::LegConfig;
use leg_dh::urdf::{LinkTree, ROOT_LINK};

const TOL: f64 = 1e-12;

/// child → (parent, pose in parent, fixed?), each child once.
type Edges = BTreeMap<String, (String, IsometryMatrix3<f64>, bool)>;

fn edges(tree: &LinkTree, anat: &Anatomical) -> Edges {
    let mut out = Edges::new();
    for (parent, child, t) in tree.fixed() {
        let old = out.insert(child.to_owned(), (parent.to_owned(), t, true));
        assert!(old.is_none(), "{child} is the child of two joints");
    }
    tree.moving(anat, |parent, child, t| {
        let old = out.insert(child.to_owned(), (parent.to_owned(), *t, false));
        assert!(old.is_none(), "{child} is the child of two joints");
    });
    out
}

/// The pose of `link` in the root, composing the edges up from it.
fn in_root(edges: &Edges, link: &str) -> IsometryMatrix3<f64> {
    let mut t = IsometryMatrix3::identity();
    let mut at = link.to_owned();
    for _ in 0..=edges.len() {
        if at == ROOT_LINK {
            return t;
        }
        let (parent, step, _) = edges
            .get(&at)
            .unwrap_or_else(|| panic!("{at} has no parent joint"));
        t = step * t;
        at = parent.clone();
    }
    panic!("{link} does not reach {ROOT_LINK}: a cycle");
}

fn max_diff(a: &IsometryMatrix3<f64>, b: &IsometryMatrix3<f64>) -> (f64, f64) {
    (
        (a.translation.vector - b.translation.vector).abs().max(),
        (a.rotation.matrix() - b.rotation.matrix()).abs().max(),
    )
}

fn anatomical() -> impl Strategy<Value = Anatomical> {
    let pi = std::f64::consts::PI;
    proptest::array::uniform10(-1.0f64..1.0).prop_map(move |u| {
        let mut a = [0.0; JOINT_COUNT];
        for (i, joint) in Joint::ALL.iter().enumerate() {
            a[i] = u[i]
                * match joint.kind() {
                    JointKind::Revolute => pi,
                    JointKind::Prismatic => 0.05,
                };
        }
        Anatomical(a)
    })
}

fn side() -> impl Strategy<Value = Side> {
    prop_oneof![Just(Side::Right), Just(Side::Left)]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]
    #[test]
    fn chain_composes_to_the_model_fk(
        anat in anatomical(),
        side in side(),
        femur in 0.2f64..0.7,
        tibia in 0.2f64..0.7,
    ) {
        let leg = Leg::new(side, femur, tibia).unwrap();
        let tree = LinkTree::new(&leg, &LegConfig::builtin().limits);
        prop_assert_eq!(tree.side(), side);
        let e = edges(&tree, &anat);
        let q = leg.to_dh(&anat);
        let frames = leg.frames(&q);
        let root_w = pelvis_from_w();
        let foot = root_w * leg.foot_pose(&q);
        let (dp, dr) = max_diff(&in_root(&e, "foot"), &foot);
        prop_assert!(dp < TOL && dr < TOL, "foot: {dp:e} m, {dr:e}");
        for (link, frame) in [("knee", KNEE_FRAME), ("tibia_top", TIBIA_TOP_FRAME), ("foot", FOOT_FRAME)] {
            let (dp, dr) = max_diff(&in_root(&e, link), &(root_w * frames.get(frame)));
            prop_assert!(dp < TOL && dr < TOL, "{link}: {dp:e} m, {dr:e}");
        }
    }
}

/// `xyz`/`rpy` of a URDF origin as URDF defines them: `T(xyz)·Rz(y)·Ry(p)·Rx(r)`.
fn urdf_origin(pose: &urdf_rs::Pose) -> IsometryMatrix3<f64> {
    let [x, y, z] = pose.xyz.0;
    let [r, p, yaw] = pose.rpy.0;
    let rot = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), p)
        * Rotation3::from_axis_angle(&Vector3::x_axis(), r);
    IsometryMatrix3::from_parts(Translation3::new(x, y, z), rot)
}

/// The child's pose in the parent that a URDF joint gives for `value`.
fn urdf_transform(j: &urdf_rs::Joint, value: f64) -> IsometryMatrix3<f64> {
    let origin = urdf_origin(&j.origin);
    let axis = Vector3::from(j.axis.xyz.0);
    match j.joint_type {
        urdf_rs::JointType::Fixed => origin,
        urdf_rs::JointType::Revolute => {
            origin * Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), value)
        }
        urdf_rs::JointType::Prismatic => origin * Translation3::from(axis * value),
        ref other => panic!("{}: unexpected joint type {other:?}", j.name),
    }
}

fn config(side: Side) -> LegConfig {
    let mut c = LegConfig::builtin();
    c.side = side;
    c
}

#[test]
fn every_urdf_joint_appears_once_with_the_urdf_parent_child_and_transform() {
    let anat = Anatomical([
        0.012, 0.7, -0.3, 0.25, 1.1, 0.015, 0.08, -0.0015, 0.002, -0.4,
    ]);
    for side in [Side::Right, Side::Left] {
        let c = config(side);
        let tree = LinkTree::new(&c.leg().unwrap(), &c.limits);
        let robot = urdf_rs::read_from_string(&tree.urdf().unwrap()).unwrap();
        let e = edges(&tree, &anat);
        assert_eq!(e.len(), robot.joints.len(), "{side:?}");
        assert_eq!(tree.joints().len(), robot.joints.len());
        for j in &robot.joints {
            let (parent, t, fixed) = e
                .get(&j.child.link)
                .unwrap_or_else(|| panic!("{side:?}: URDF joint {} not in the tree", j.name));
            assert_eq!(parent, &j.parent.link, "{}", j.name);
            assert_eq!(
                *fixed,
                j.joint_type == urdf_rs::JointType::Fixed,
                "{}",
                j.name
            );
            let value = Joint::from_name(&j.name).map_or(0.0, |joint| anat.get(joint));
            // The URDF text rounds nothing, but rpy → matrix is not bit-exact.
            let (dp, dr) = max_diff(t, &urdf_transform(j, value));
            assert!(
                dp < TOL && dr < TOL,
                "{side:?} {}: {dp:e} m, {dr:e}",
                j.name
            );
        }
        // Every non-root link is some joint's child, and the moving joints are the
        // canonical ones, in DH order.
        assert_eq!(robot.links.len(), e.len() + 1);
        let moving: Vec<&str> = tree
            .joints()
            .iter()
            .filter_map(|j| j.motion.joint().map(|k| k.name()))
            .collect();
        assert_eq!(moving, leg_dh::model::JOINT_NAMES);
        let mut order = Vec::new();
        tree.moving(&anat, |_, child, _| order.push(child.to_owned()));
        let children: Vec<String> = Joint::ALL
            .iter()
            .map(|k| {
                robot
                    .joints
                    .iter()
                    .find(|j| j.name == k.name())
                    .map(|j| j.child.link.clone())
                    .unwrap()
            })
            .collect();
        assert_eq!(order, children);
    }
}

#[test]
fn fixed_joints_are_the_marker_frames() {
    let tree = {
        let c = LegConfig::builtin();
        LinkTree::new(&c.leg().unwrap(), &c.limits)
    };
    let fixed: Vec<(&str, &str)> = tree.fixed().map(|(p, c, _)| (p, c)).collect();
    assert_eq!(
        fixed,
        [
            ("femur", "knee"),
            ("knee_gap_link", "tibia_top"),
            ("tibia", "foot")
        ]
    );
}
