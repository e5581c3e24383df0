//! The command path's rules, without ROS: a desired joint vector (from `LegJointAngles`
//! or merged from a `JointState`) is checked field by field (finite, known joint, range,
//! locked joint, procedure), then against the step limit, and only then becomes a foot
//! target. A rejection says which field and which limit; nothing is ever clamped.

use nalgebra::{IsometryMatrix3, Rotation3, Translation3, Vector3};

use crate::config::{Calibration, LegConfig};
use crate::measure::RigidPose;
use crate::model::limits::validate;
use crate::model::{pelvis_from_w, Anatomical, Joint, JointError, Leg, SlidingCurve};

/// Why a command produced no foot target. `field()` names what was wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Rejection {
    #[error(transparent)]
    Joint(#[from] JointError),
    #[error("procedure: {0}")]
    Procedure(String),
    #[error("name: unknown joint '{0}' (canonical names: {names})", names = crate::model::JOINT_NAMES.join(", "))]
    UnknownJoint(String),
    #[error("name: joint '{0}' is named twice")]
    DuplicateJoint(String),
    #[error("position: {positions} positions for {names} names (must be equal)")]
    Lengths { names: usize, positions: usize },
    #[error("max_foot_step: the foot would move {distance:.6} m from {from}, more than max_foot_step {limit} m")]
    Step {
        distance: f64,
        limit: f64,
        from: &'static str,
    },
}

impl Rejection {
    /// The message field (or parameter) the rejection is about.
    pub fn field(&self) -> String {
        match self {
            Rejection::Joint(e) => e.joint().name().to_owned(),
            Rejection::Procedure(_) => "procedure".into(),
            Rejection::UnknownJoint(_) | Rejection::DuplicateJoint(_) => "name".into(),
            Rejection::Lengths { .. } => "position".into(),
            Rejection::Step { .. } => "max_foot_step".into(),
        }
    }
}

/// What a command is checked against: rebuilt whenever a parameter changes.
#[derive(Debug, Clone)]
pub struct CommandModel {
    pub config: LegConfig,
    pub leg: Leg,
    pub curve: SlidingCurve,
    pub max_foot_step: f64,
    pub apply_coupling: bool,
}

/// An accepted command: the joint vector the model was run on and the foot in W.
#[derive(Debug, Clone, PartialEq)]
pub struct Accepted {
    pub angles: Anatomical,
    pub foot_w: IsometryMatrix3<f64>,
}

/// The last accepted command, which the step limit and JointState merging start from.
#[derive(Debug, Clone, Default)]
pub struct CommandGate {
    /// The last accepted joint values as commanded (JointState merges onto these).
    last: Anatomical,
    /// The last accepted target's foot position in W (recomputed when the model changes).
    last_foot_w: Option<Vector3<f64>>,
    last_accepted_angles: Option<Anatomical>,
}

impl CommandGate {
    pub fn new() -> Self {
        Self::default()
    }

    /// The values a JointState names replace the last accepted ones; the rest stay.
    pub fn merge_joint_state(
        &self,
        names: &[String],
        positions: &[f64],
    ) -> Result<Anatomical, Rejection> {
        if names.len() != positions.len() {
            return Err(Rejection::Lengths {
                names: names.len(),
                positions: positions.len(),
            });
        }
        let mut out = self.last;
        let mut seen = [false; crate::model::JOINT_COUNT];
        for (name, value) in names.iter().zip(positions) {
            let joint =
                Joint::from_name(name).ok_or_else(|| Rejection::UnknownJoint(name.clone()))?;
            if std::mem::replace(&mut seen[joint.index()], true) {
                return Err(Rejection::DuplicateJoint(name.clone()));
            }
            out.set(joint, *value);
        }
        Ok(out)
    }

    /// Checks `anat` for `procedure` ("" = the configured one) and the step limit from
    /// the last accepted target, else `measured_foot_w` (fresh tracking), else the
    /// straight leg. On success it becomes the last accepted command.
    pub fn accept(
        &mut self,
        model: &CommandModel,
        anat: Anatomical,
        procedure: &str,
        measured_foot_w: Option<Vector3<f64>>,
    ) -> Result<Accepted, Rejection> {
        let proc = model
            .config
            .procedure(Some(procedure))
            .map_err(|e| Rejection::Procedure(strip_procedure(&e.to_string())))?;
        validate(&anat, &model.config.limits, proc)?;
        let mut run = anat;
        if model.apply_coupling {
            run.set(
                Joint::KneeSliding,
                model.curve.eval(anat.get(Joint::KneeFlexion)),
            );
            validate(&run, &model.config.limits, proc)?;
        }
        let foot_w = model.leg.foot_pose(&run.to_dh());
        let (from, base) = match (self.last_foot_w, measured_foot_w) {
            (Some(p), _) => ("the last accepted target", p),
            (None, Some(m)) => ("the measured foot", m),
            (None, None) => (
                "the straight leg",
                model
                    .leg
                    .foot_pose(&Anatomical::STRAIGHT.to_dh())
                    .translation
                    .vector,
            ),
        };
        let distance = (foot_w.translation.vector - base).norm();
        // A NaN distance is refused too.
        if distance.is_nan() || distance > model.max_foot_step {
            return Err(Rejection::Step {
                distance,
                limit: model.max_foot_step,
                from,
            });
        }
        self.last = anat;
        self.last_accepted_angles = Some(run);
        self.last_foot_w = Some(foot_w.translation.vector);
        Ok(Accepted {
            angles: run,
            foot_w,
        })
    }

    /// After a parameter change: the last target as the new model puts it, so the step
    /// limit compares like with like.
    pub fn model_changed(&mut self, model: &CommandModel) {
        if let Some(a) = self.last_accepted_angles {
            self.last_foot_w = Some(model.leg.foot_pose(&a.to_dh()).translation.vector);
        }
    }
}

fn strip_procedure(s: &str) -> String {
    s.strip_prefix("procedure: ").unwrap_or(s).to_owned()
}

/// W in the tracking frame: the pelvis body's pose composed with the calibration
/// (hip centre and W's axes in the pelvis body's frame).
pub fn tracking_from_w(pelvis: &RigidPose, calibration: &Calibration) -> IsometryMatrix3<f64> {
    let r_cal = calibration
        .model_frame_orientation
        .to_rotation_matrix()
        .into_inner();
    IsometryMatrix3::from_parts(
        Translation3::from(pelvis.point(&calibration.hip_center)),
        Rotation3::from_matrix_unchecked(pelvis.rotation * r_cal),
    )
}

/// The foot target in the tracking frame when a fresh pelvis pose is known, else in the
/// URDF root `pelvis`.
pub fn foot_target(
    foot_w: &IsometryMatrix3<f64>,
    pelvis: Option<&RigidPose>,
    calibration: &Calibration,
) -> IsometryMatrix3<f64> {
    match pelvis {
        Some(p) => tracking_from_w(p, calibration) * foot_w,
        None => pelvis_from_w() * foot_w,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(step: f64) -> CommandModel {
        let config = LegConfig::builtin();
        CommandModel {
            leg: config.leg().unwrap(),
            curve: SlidingCurve::new(
                &config.coupling.flexion_knots,
                &config.coupling.sliding_knots,
            )
            .unwrap(),
            config,
            max_foot_step: step,
            apply_coupling: false,
        }
    }

    fn with(j: Joint, v: f64) -> Anatomical {
        let mut a = Anatomical::STRAIGHT;
        a.set(j, v);
        a
    }

    #[test]
    fn a_valid_command_gives_the_models_foot() {
        let m = model(10.0);
        let mut g = CommandGate::new();
        let a = with(Joint::KneeFlexion, 0.5);
        let acc = g.accept(&m, a, "", None).unwrap();
        assert_eq!(acc.foot_w, m.leg.foot_pose(&a.to_dh()));
    }

    #[test]
    fn field_checks_come_first_and_name_the_field() {
        let m = model(0.001);
        let mut g = CommandGate::new();
        let e = g
            .accept(&m, with(Joint::KneeVarus, f64::NAN), "", None)
            .unwrap_err();
        assert_eq!(e.field(), "knee_varus");
        let e = g
            .accept(&m, with(Joint::HipFlexion, 3.0), "", None)
            .unwrap_err();
        assert_eq!(e.field(), "hip_flexion");
        assert!(e.to_string().contains("outside its limit"), "{e}");
        let e = g
            .accept(&m, Anatomical::STRAIGHT, "nope", None)
            .unwrap_err();
        assert_eq!(e.field(), "procedure");
        assert!(e.to_string().contains("unknown procedure 'nope'"), "{e}");
        let e = g
            .accept(&m, with(Joint::KneeGap, 0.001), "knee_arthroscopy", None)
            .unwrap_err();
        assert_eq!(e.field(), "knee_gap");
        // Valid values, but the foot moves 0.372·sin(0.5) m: the step limit.
        let e = g
            .accept(&m, with(Joint::KneeFlexion, 0.5), "", None)
            .unwrap_err();
        assert_eq!(e.field(), "max_foot_step");
        assert!(e.to_string().contains("the straight leg"), "{e}");
    }

    #[test]
    fn the_step_limit_starts_from_the_last_target_then_the_measured_foot() {
        let m = model(0.020);
        let mut g = CommandGate::new();
        // 0.04 rad of knee flexion moves the foot 0.372·2·sin(0.02) ≈ 14.9 mm.
        let step = 0.04;
        let measured = m
            .leg
            .foot_pose(&with(Joint::KneeFlexion, 0.3).to_dh())
            .translation
            .vector;
        assert!(g
            .accept(&m, with(Joint::KneeFlexion, step), "", Some(measured))
            .is_err());
        assert!(g
            .accept(&m, with(Joint::KneeFlexion, 0.3 + step), "", Some(measured))
            .is_ok());
        assert!(g
            .accept(&m, with(Joint::KneeFlexion, 0.3 + 2.0 * step), "", None)
            .is_ok());
        let e = g
            .accept(&m, with(Joint::KneeFlexion, 0.3), "", None)
            .unwrap_err();
        assert!(e.to_string().contains("last accepted target"), "{e}");
        // A rejected command changes nothing.
        assert!(g
            .accept(&m, with(Joint::KneeFlexion, 0.3 + 3.0 * step), "", None)
            .is_ok());
    }

    #[test]
    fn joint_states_merge_onto_the_last_accepted_values() {
        let m = model(10.0);
        let mut g = CommandGate::new();
        g.accept(&m, with(Joint::HipFlexion, 0.2), "", None)
            .unwrap();
        let a = g
            .merge_joint_state(&["knee_flexion".into()], &[0.4])
            .unwrap();
        assert_eq!(a.get(Joint::HipFlexion), 0.2);
        assert_eq!(a.get(Joint::KneeFlexion), 0.4);
        let e = g.merge_joint_state(&["knee".into()], &[0.4]).unwrap_err();
        assert_eq!(e.field(), "name");
        let e = g
            .merge_joint_state(&["knee_flexion".into()], &[])
            .unwrap_err();
        assert_eq!(e.field(), "position");
        let e = g
            .merge_joint_state(&["knee_flexion".into(), "knee_flexion".into()], &[0.1, 0.2])
            .unwrap_err();
        assert_eq!(e.field(), "name");
        // NaN passes the merge and is caught by validation, naming the joint.
        let a = g
            .merge_joint_state(&["knee_gap".into()], &[f64::NAN])
            .unwrap();
        assert_eq!(g.accept(&m, a, "", None).unwrap_err().field(), "knee_gap");
    }

    #[test]
    fn coupling_replaces_the_commanded_sliding_when_asked() {
        let mut m = model(10.0);
        m.apply_coupling = true;
        let mut g = CommandGate::new();
        let acc = g
            .accept(&m, with(Joint::KneeFlexion, 1.5114551322270893), "", None)
            .unwrap();
        assert!((acc.angles.get(Joint::KneeSliding) - 0.0145).abs() < 1e-12);
    }

    #[test]
    fn foot_target_frames() {
        let c = LegConfig::builtin();
        let foot = c.leg().unwrap().foot_pose(&Anatomical::STRAIGHT.to_dh());
        // No pelvis: URDF root, W rotated by Rz(-pi/2); the point stays on -z.
        let t = foot_target(&foot, None, &c.calibration);
        assert!((t.translation.vector - Vector3::new(0.0, 0.0, -0.825)).norm() < 1e-12);
        // A pelvis body at (1, 2, 3), identity rotation and calibration: a translation.
        let p = RigidPose::from_parts("pelvis", [1.0, 2.0, 3.0], [0.0, 0.0, 0.0, 1.0]).unwrap();
        let t = foot_target(&foot, Some(&p), &c.calibration);
        assert!((t.translation.vector - Vector3::new(1.0, 2.0, 3.0 - 0.825)).norm() < 1e-12);
    }
}
