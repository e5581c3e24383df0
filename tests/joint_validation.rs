//! Bad joint vectors against the default patient's limits: each is rejected naming the
//! joint, its value and the limit, and nothing but `clamp` ever changes a value.

use leg_dh::model::limits::{clamp, validate};
use leg_dh::model::{Anatomical, Joint, JointError};
use leg_dh::params::LegConfig;

fn check(anat: Anatomical, procedure: &str) -> Result<(), JointError> {
    let c = LegConfig::builtin();
    validate(&anat, &c.limits, c.procedure(Some(procedure)).unwrap())
}

fn with(joint: Joint, value: f64) -> Anatomical {
    let mut a = Anatomical::STRAIGHT;
    a.set(joint, value);
    a
}

#[test]
fn nan_is_rejected() {
    let err = check(with(Joint::KneeFlexion, f64::NAN), "full").unwrap_err();
    assert_eq!(err.joint(), Joint::KneeFlexion);
    assert!(err.to_string().contains("knee_flexion: value NaN"), "{err}");
}

#[test]
fn infinity_is_rejected() {
    let err = check(with(Joint::BodyAlign, f64::INFINITY), "full").unwrap_err();
    assert!(
        err.to_string().starts_with("body_align: value inf"),
        "{err}"
    );
}

#[test]
fn knee_flexion_beyond_140_degrees_is_rejected_with_its_limit() {
    let err = check(with(Joint::KneeFlexion, 150f64.to_radians()), "full").unwrap_err();
    let text = err.to_string();
    assert!(text.starts_with("knee_flexion: 2.61799"), "{text}");
    assert!(
        text.contains("[-0.0872664625997") && text.contains("2.44346095279"),
        "{text}"
    );
}

#[test]
fn knee_gap_below_zero_is_rejected_in_metres() {
    let err = check(with(Joint::KneeGap, -0.0005), "full").unwrap_err();
    assert_eq!(
        err.to_string(),
        "knee_gap: -0.0005 m is outside its limit [0, 0.003] m"
    );
}

#[test]
fn knee_arthroscopy_refuses_hip_rotation_sliding_and_gap() {
    for (joint, v) in [
        (Joint::HipRotation, 0.1),
        (Joint::KneeSliding, 0.005),
        (Joint::KneeGap, 0.001),
    ] {
        let err = check(with(joint, v), "knee_arthroscopy").unwrap_err();
        assert!(matches!(err, JointError::LockedJointMoved { .. }), "{err}");
        assert_eq!(err.joint(), joint);
        assert!(err.to_string().contains("knee_arthroscopy"));
        assert!(check(with(joint, v), "full").is_ok());
    }
}

#[test]
fn the_first_bad_joint_in_dh_order_is_named() {
    let mut a = with(Joint::KneeRotation, f64::NAN);
    a.set(Joint::HipAdduction, 3.0);
    assert_eq!(check(a, "full").unwrap_err().joint(), Joint::HipAdduction);
}

#[test]
fn validation_does_not_clamp_and_clamp_does() {
    let c = LegConfig::builtin();
    let a = with(Joint::HipFlexion, 3.0);
    assert!(check(a, "full").is_err());
    assert_eq!(a.get(Joint::HipFlexion), 3.0);
    let (clamped, changed) = clamp(&a, &c.limits, c.procedure(None).unwrap()).unwrap();
    assert!((clamped.get(Joint::HipFlexion) - 120f64.to_radians()).abs() < 1e-15);
    assert!(changed[Joint::HipFlexion.index()]);
    assert!(check(clamped, "full").is_ok());
}
