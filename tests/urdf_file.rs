//! `urdf/leg_9dof.urdf` is exactly what the code generates for the default patient, and
//! its joints carry the canonical names and the configured limits.

use leg_dh::model::{Joint, JOINT_NAMES};
use leg_dh::params::LegConfig;

const FILE: &str = include_str!("../urdf/leg_9dof.urdf");

#[test]
fn checked_in_urdf_equals_the_generated_one() {
    let generated = {
        let c = LegConfig::builtin();
        leg_dh::urdf::LinkTree::new(&c.leg().unwrap(), &c.limits)
            .urdf()
            .unwrap()
    };
    assert!(
        FILE == generated,
        "urdf/leg_9dof.urdf is stale: regenerate with `cargo run --release -- urdf -o urdf/leg_9dof.urdf`"
    );
}

#[test]
fn movable_joints_are_the_canonical_ones_with_config_limits() {
    let robot = urdf_rs::read_from_string(FILE).unwrap();
    let movable: Vec<&urdf_rs::Joint> = robot
        .joints
        .iter()
        .filter(|j| j.joint_type != urdf_rs::JointType::Fixed)
        .collect();
    let names: Vec<&str> = movable.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names, JOINT_NAMES);
    let limits = LegConfig::builtin().limits;
    for (j, joint) in movable.iter().zip(Joint::ALL) {
        assert_eq!(j.limit.lower, limits.get(joint).lower, "{}", j.name);
        assert_eq!(j.limit.upper, limits.get(joint).upper, "{}", j.name);
    }
    for link in ["pelvis", "femur", "knee", "tibia_top", "tibia", "foot"] {
        assert!(
            robot.links.iter().any(|l| l.name == link),
            "missing link {link}"
        );
    }
}
