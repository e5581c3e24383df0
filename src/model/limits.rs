//! Joint limits and procedure profiles, and the validation that stands between a
//! requested joint vector and the model. Rejection is the rule; clamping is a separate,
//! explicit call so nothing is ever clamped silently.

use super::joints::{Anatomical, Joint, JOINT_COUNT};

/// Inclusive anatomical range of one joint (rad or m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limit {
    /// The least value allowed (rad or m).
    pub lower: f64,
    /// The greatest value allowed (rad or m).
    pub upper: f64,
}

impl Limit {
    /// `lower <= value <= upper` (false for NaN).
    pub fn contains(&self, value: f64) -> bool {
        self.lower <= value && value <= self.upper
    }
}

/// Per-joint limits in canonical order. Defaults come from the parameter schema.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits(pub [Limit; JOINT_COUNT]);

impl JointLimits {
    /// The limit of `joint`.
    pub fn get(&self, joint: Joint) -> Limit {
        self.0[joint.index()]
    }
}

/// A named procedure: which joints are free. Locked joints stay at the straight leg (0).
#[derive(Debug, Clone, PartialEq)]
pub struct Procedure {
    /// The procedure's name, as commands and parameters give it (e.g. `full`).
    pub name: String,
    /// Per joint in canonical order: true if the procedure uses it, false if locked at 0.
    pub free: [bool; JOINT_COUNT],
}

impl Procedure {
    /// Every joint free.
    pub fn full() -> Self {
        Self {
            name: "full".to_owned(),
            free: [true; JOINT_COUNT],
        }
    }

    /// Whether the procedure lets `joint` move.
    pub fn is_free(&self, joint: Joint) -> bool {
        self.free[joint.index()]
    }
}

/// Why a joint vector was rejected; every variant names the joint and the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum JointError {
    /// A value is NaN or infinite.
    #[error("{joint}: value {value} is not a finite number")]
    NotFinite {
        /// The joint.
        joint: Joint,
        /// The value given.
        value: f64,
    },
    /// A value lies outside its joint's limit.
    #[error("{joint}: {value} {unit} is outside its limit [{lower}, {upper}] {unit}", unit = joint.unit())]
    OutOfRange {
        /// The joint.
        joint: Joint,
        /// The value given (rad or m).
        value: f64,
        /// The limit's lower end (rad or m).
        lower: f64,
        /// The limit's upper end (rad or m).
        upper: f64,
    },
    /// A joint the procedure locks was given a value other than 0.
    #[error("{joint}: {value} {unit} moves a joint that procedure '{procedure}' locks at 0 {unit} (straight leg)", unit = joint.unit())]
    LockedJointMoved {
        /// The joint.
        joint: Joint,
        /// The value given (rad or m).
        value: f64,
        /// The procedure that locks it.
        procedure: String,
    },
}

impl JointError {
    /// The joint the error is about.
    pub fn joint(&self) -> Joint {
        match self {
            JointError::NotFinite { joint, .. }
            | JointError::OutOfRange { joint, .. }
            | JointError::LockedJointMoved { joint, .. } => *joint,
        }
    }
}

/// Accepts `anat` only if every value is finite, inside its limit, and zero on every
/// joint the procedure locks. The first offending joint in DH order is reported.
pub fn validate(
    anat: &Anatomical,
    limits: &JointLimits,
    procedure: &Procedure,
) -> Result<(), JointError> {
    for joint in Joint::ALL {
        let value = anat.get(joint);
        if !value.is_finite() {
            return Err(JointError::NotFinite { joint, value });
        }
        let limit = limits.get(joint);
        if !limit.contains(value) {
            return Err(JointError::OutOfRange {
                joint,
                value,
                lower: limit.lower,
                upper: limit.upper,
            });
        }
        if !procedure.is_free(joint) && value != 0.0 {
            return Err(JointError::LockedJointMoved {
                joint,
                value,
                procedure: procedure.name.clone(),
            });
        }
    }
    Ok(())
}

/// The explicit alternative to rejection: brings each value into its limit and each
/// locked joint to 0, and says which joints it changed. Non-finite values are still
/// refused, because there is no nearest valid value to a NaN.
pub fn clamp(
    anat: &Anatomical,
    limits: &JointLimits,
    procedure: &Procedure,
) -> Result<(Anatomical, [bool; JOINT_COUNT]), JointError> {
    let mut out = *anat;
    let mut changed = [false; JOINT_COUNT];
    for joint in Joint::ALL {
        let value = anat.get(joint);
        if !value.is_finite() {
            return Err(JointError::NotFinite { joint, value });
        }
        let limit = limits.get(joint);
        let target = if procedure.is_free(joint) {
            value.clamp(limit.lower, limit.upper)
        } else {
            0.0
        };
        if target != value {
            out.set(joint, target);
            changed[joint.index()] = true;
        }
    }
    Ok((out, changed))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> JointLimits {
        JointLimits(
            [Limit {
                lower: -1.0,
                upper: 1.0,
            }; JOINT_COUNT],
        )
    }

    fn arthroscopy() -> Procedure {
        let mut free = [true; JOINT_COUNT];
        free[Joint::KneeGap.index()] = false;
        Procedure {
            name: "knee_arthroscopy".into(),
            free,
        }
    }

    #[test]
    fn nan_and_infinity_are_rejected_naming_the_joint() {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut a = Anatomical::STRAIGHT;
            a.set(Joint::KneeVarus, bad);
            let err = validate(&a, &limits(), &Procedure::full()).unwrap_err();
            assert_eq!(err.joint(), Joint::KneeVarus);
            assert!(err.to_string().starts_with("knee_varus:"), "{err}");
        }
    }

    #[test]
    fn out_of_range_names_joint_value_and_limit() {
        let mut a = Anatomical::STRAIGHT;
        a.set(Joint::HipFlexion, 1.5);
        let err = validate(&a, &limits(), &Procedure::full()).unwrap_err();
        assert_eq!(
            err,
            JointError::OutOfRange {
                joint: Joint::HipFlexion,
                value: 1.5,
                lower: -1.0,
                upper: 1.0
            }
        );
        assert_eq!(
            err.to_string(),
            "hip_flexion: 1.5 rad is outside its limit [-1, 1] rad"
        );
        // Limits are inclusive.
        a.set(Joint::HipFlexion, 1.0);
        assert!(validate(&a, &limits(), &Procedure::full()).is_ok());
    }

    #[test]
    fn moving_a_locked_joint_is_rejected_even_inside_its_limit() {
        let mut a = Anatomical::STRAIGHT;
        a.set(Joint::KneeGap, 0.001);
        let err = validate(&a, &limits(), &arthroscopy()).unwrap_err();
        assert!(matches!(
            err,
            JointError::LockedJointMoved {
                joint: Joint::KneeGap,
                ..
            }
        ));
        assert!(
            err.to_string().contains("knee_gap") && err.to_string().contains("knee_arthroscopy")
        );
        assert!(validate(&a, &limits(), &Procedure::full()).is_ok());
    }

    #[test]
    fn clamp_is_explicit_and_reports_what_it_changed() {
        let mut a = Anatomical::STRAIGHT;
        a.set(Joint::HipFlexion, 3.0);
        a.set(Joint::KneeGap, 0.5);
        let (c, changed) = clamp(&a, &limits(), &arthroscopy()).unwrap();
        assert_eq!(c.get(Joint::HipFlexion), 1.0);
        assert_eq!(c.get(Joint::KneeGap), 0.0);
        assert!(changed[Joint::HipFlexion.index()] && changed[Joint::KneeGap.index()]);
        assert_eq!(changed.iter().filter(|c| **c).count(), 2);
        a.set(Joint::BodyAlign, f64::NAN);
        assert!(clamp(&a, &limits(), &arthroscopy()).is_err());
    }
}
