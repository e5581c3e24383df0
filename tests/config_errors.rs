//! Each malformed or invalid parameter file is refused with an error that names the key.

use leg_dh::model::{Joint, Side};
use leg_dh::params::{ConfigError, LegConfig};

fn params(body: &str) -> String {
    let indented: String = body.lines().map(|l| format!("    {l}\n")).collect();
    format!("leg_dh:\n  ros__parameters:\n{indented}")
}

fn refused(body: &str) -> ConfigError {
    LegConfig::from_yaml_str(&params(body)).expect_err("config should be refused")
}

fn assert_key(err: &ConfigError, key: &str, reason_part: &str) {
    assert_eq!(err.key(), Some(key), "{err}");
    assert!(
        err.to_string().contains(reason_part),
        "'{err}' lacks '{reason_part}'"
    );
}

#[test]
fn partial_file_takes_defaults_for_the_rest() {
    let c = LegConfig::from_yaml_str(&params("patient:\n  tibia_length: 0.40\n")).unwrap();
    assert_eq!(c.tibia_length, 0.40);
    assert_eq!(c.femur_length, 0.453);
    assert_eq!(c.side, Side::Right);
    assert_eq!(c.limits, LegConfig::builtin().limits);
}

#[test]
fn partial_limit_keeps_the_other_bound() {
    let c =
        LegConfig::from_yaml_str(&params("joint_limits:\n  knee_flexion: {upper: 2.0}\n")).unwrap();
    let l = c.limits.get(Joint::KneeFlexion);
    assert_eq!(l.upper, 2.0);
    assert_eq!(
        l.lower,
        LegConfig::builtin().limits.get(Joint::KneeFlexion).lower
    );
}

#[test]
fn wildcard_section_applies_and_node_section_overrides_it() {
    let text = "/**:\n  ros__parameters:\n    patient: {side: left, femur_length: 0.5}\n\
                leg_dh:\n  ros__parameters:\n    patient: {femur_length: 0.41}\n";
    let c = LegConfig::from_yaml_str(text).unwrap();
    assert_eq!(c.side, Side::Left);
    assert_eq!(c.femur_length, 0.41);
}

#[test]
fn malformed_yaml_is_refused() {
    let err = LegConfig::from_yaml_str("leg_dh: [ros__parameters: {\n").unwrap_err();
    assert!(
        matches!(
            err,
            ConfigError::Param(leg_dh::params::ParamError::Malformed(_))
        ),
        "{err}"
    );
}

#[test]
fn file_without_the_node_section_is_refused() {
    let err = LegConfig::from_yaml_str("other_node:\n  ros__parameters: {}\n").unwrap_err();
    assert!(err.to_string().contains("leg_dh: ros__parameters"), "{err}");
}

#[test]
fn zero_femur_length_is_refused() {
    assert_key(
        &refused("patient: {femur_length: 0.0}"),
        "patient.femur_length",
        "outside [0.2, 0.7] m",
    );
}

#[test]
fn negative_tibia_length_is_refused() {
    assert_key(
        &refused("patient: {tibia_length: -0.3}"),
        "patient.tibia_length",
        "outside [0.15, 0.6] m",
    );
}

#[test]
fn non_numeric_length_is_refused() {
    assert_key(
        &refused("patient: {femur_length: long}"),
        "patient.femur_length",
        "expected a double, got long",
    );
}

#[test]
fn unknown_side_is_refused() {
    assert_key(
        &refused("patient: {side: middle}"),
        "patient.side",
        "middle",
    );
}

#[test]
fn unknown_patient_key_is_refused() {
    assert_key(
        &refused("patient: {femur_lenght: 0.4}"),
        "patient.femur_lenght",
        "no such parameter",
    );
}

#[test]
fn inverted_limit_is_refused() {
    let err = refused("joint_limits:\n  knee_flexion: {lower: 1.0, upper: 0.5}");
    assert_key(&err, "joint_limits.knee_flexion", "inverted");
}

#[test]
fn limit_excluding_the_straight_leg_is_refused() {
    let err = refused("joint_limits:\n  knee_flexion: {lower: 0.1, upper: 0.5}");
    assert_key(&err, "joint_limits.knee_flexion", "straight leg");
}

#[test]
fn non_finite_limit_is_refused() {
    assert_key(
        &refused("joint_limits:\n  hip_flexion: {upper: .nan}"),
        "joint_limits.hip_flexion.upper",
        "NaN is outside",
    );
}

#[test]
fn unknown_joint_in_limits_is_refused() {
    let err = refused("joint_limits:\n  knee_flexon: {lower: 0.0}");
    assert_key(&err, "joint_limits.knee_flexon.lower", "no such parameter");
}

#[test]
fn unknown_joint_in_procedure_is_refused() {
    let err = refused("procedures:\n  hip_only: [hip_flexion, hip_twist]");
    assert_key(
        &err,
        "procedures.hip_only",
        "unknown joint name 'hip_twist'",
    );
}

#[test]
fn duplicate_joint_in_procedure_is_refused() {
    let err = refused("procedures:\n  p: [hip_flexion, hip_flexion]");
    assert_key(&err, "procedures.p", "twice");
}

#[test]
fn unknown_default_procedure_is_refused() {
    assert_key(
        &refused("procedure: hip_replacement"),
        "procedure",
        "hip_replacement",
    );
}

#[test]
fn unknown_top_level_parameter_is_refused() {
    let err = refused("femur_length: 0.4");
    assert!(err.to_string().contains("femur_length"), "{err}");
}

#[test]
fn missing_file_is_an_io_error_naming_the_path() {
    let err = LegConfig::from_file(std::path::Path::new("/nonexistent/leg.yaml")).unwrap_err();
    assert!(err.to_string().contains("/nonexistent/leg.yaml"), "{err}");
}

/// One parameter written twice in a section, in two spellings, is refused naming both
/// places, whichever comes first (otherwise the later line would silently win).
#[test]
fn a_parameter_given_twice_in_two_spellings_is_refused_naming_both() {
    for (body, key, first, second) in [
        (
            "patient: {femur_length: 0.40}\npatient.femur_length: 0.50",
            "patient.femur_length",
            "`patient: {femur_length: …}`",
            "`patient.femur_length: …`",
        ),
        (
            "patient.femur_length: 0.50\npatient:\n  femur_length: 0.40",
            "patient.femur_length",
            "`patient.femur_length: …`",
            "`patient: {femur_length: …}`",
        ),
        (
            "calibration: {pelvis.hip_center: [0.0, 0.0, 0.0]}\n\
             calibration.pelvis: {hip_center: [0.01, 0.0, 0.0]}",
            "calibration.pelvis.hip_center",
            "`calibration: {pelvis.hip_center: …}`",
            "`calibration.pelvis: {hip_center: …}`",
        ),
        (
            "calibration:\n  pelvis:\n    hip_center: [0.0, 0.0, 0.0]\n\
             calibration.pelvis.hip_center: [0.01, 0.0, 0.0]",
            "calibration.pelvis.hip_center",
            "`calibration: {pelvis: {hip_center: …}}`",
            "`calibration.pelvis.hip_center: …`",
        ),
        (
            "joint_limits.knee_flexion: {upper: 2.0}\njoint_limits: {knee_flexion.upper: 2.1}",
            "joint_limits.knee_flexion.upper",
            "`joint_limits.knee_flexion: {upper: …}`",
            "`joint_limits: {knee_flexion.upper: …}`",
        ),
    ] {
        let err = refused(body);
        assert_key(&err, key, "given twice in 'leg_dh: ros__parameters:'");
        let text = err.to_string();
        assert!(
            text.contains(&format!("as {first} and as {second}")),
            "{body}: {text}"
        );
    }
}

/// Sections still override one another (and files, and `-p`): only a repeat inside one
/// section is refused.
#[test]
fn a_parameter_in_two_sections_is_an_override_not_a_repeat() {
    let text = "/**:\n  ros__parameters:\n    patient.femur_length: 0.5\n\
                leg_dh:\n  ros__parameters:\n    patient: {femur_length: 0.41}\n";
    assert_eq!(LegConfig::from_yaml_str(text).unwrap().femur_length, 0.41);
    // A key repeated in one mapping is the YAML parser's to refuse, as before.
    let err = refused("patient:\n  femur_length: 0.4\n  femur_length: 0.5");
    assert!(err.to_string().contains("duplicate"), "{err}");
}
