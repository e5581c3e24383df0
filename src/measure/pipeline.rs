//! One synchronized sample of pelvis, femur and tibia poses → one [`Measurement`].
//!
//! The computation runs in W (hip center, x lateral, y anterior, z superior). The model
//! side is the patient's own table (src/model/table.rs); only the angle extraction, whose
//! formulas are written for a right leg, sees a left leg's vectors through the table's
//! mirror (docs/model.md §1, §6). Reported points and error vectors are in the tracking
//! frame, as the node's `ModelError` message carries them.

use nalgebra::{IsometryMatrix3, Matrix3, Rotation3, Translation3, Vector3};

use super::angles::{segment_frame, xyz};
use super::uncertainty::UncertaintyInputs;
use super::uncertainty::{bound, UncertaintyBound};
use super::CtLandmarks;
use super::{MeasureError, RigidPose, SegmentLengths};
use crate::model::coupling::CouplingError;
use crate::model::{
    Anatomical, Joint, JointLimits, KneeCoupling, Leg, LegError, Side, JOINT_COUNT,
};

/// Why a [`Measurer`] could not be built from its parameters.
#[derive(Debug, thiserror::Error)]
pub enum MeasurerError {
    /// The leg (side, segment lengths) is invalid.
    #[error(transparent)]
    Leg(#[from] LegError),
    /// The knee coupling curves are invalid.
    #[error("coupling: {0}")]
    Coupling(#[from] CouplingError),
}

/// Everything the pipeline knows about one sample. Points and errors in the tracking
/// frame (m); `*_w` fields in W for workspace plots; angles anatomical (rad, m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Hip-joint center (m, tracking frame).
    pub hip: Vector3<f64>,
    /// Measured knee point, the femoral condyle center (m, tracking frame).
    pub knee_measured: Vector3<f64>,
    /// Measured top of the tibia (m, tracking frame).
    pub tibia_top_measured: Vector3<f64>,
    /// Measured foot point, the ankle center (m, tracking frame).
    pub foot_measured: Vector3<f64>,
    /// Measured joint vector. `body_align` is 0 by construction: W's origin is the
    /// measured hip center.
    pub angles: Anatomical,
    /// Measured values outside their configured limit: reported and flagged, not dropped.
    pub out_of_limits: [bool; JOINT_COUNT],
    /// The model's knee on the measured angles (m, tracking frame).
    pub knee_model: Vector3<f64>,
    /// The paper's model: measured hip and knee angles, knee translations zero.
    pub foot_model: Vector3<f64>,
    /// The coupled model: the knee translations from the coupling curves of knee_flexion.
    pub foot_model_coupled: Vector3<f64>,
    /// `knee_model − knee_measured` (m, tracking frame).
    pub knee_error: Vector3<f64>,
    /// `foot_model − foot_measured` (m, tracking frame): the paper's model error.
    pub foot_error: Vector3<f64>,
    /// `foot_model_coupled − foot_measured` (m, tracking frame).
    pub foot_error_coupled: Vector3<f64>,
    /// Norm of `knee_error` (m).
    pub knee_error_norm: f64,
    /// Norm of `foot_error` (m).
    pub foot_error_norm: f64,
    /// Norm of `foot_error_coupled` (m), the figure judged against the bound.
    pub foot_error_coupled_norm: f64,
    /// e_max of the paper (m).
    pub uncertainty_bound: f64,
    /// The coupled model's foot error is within e_max.
    pub within_bound: bool,
    /// Measured knee point in W (m).
    pub knee_measured_w: Vector3<f64>,
    /// Measured foot point in W (m).
    pub foot_measured_w: Vector3<f64>,
    /// The model's knee in W (m).
    pub knee_model_w: Vector3<f64>,
    /// The paper's model foot in W (m).
    pub foot_model_w: Vector3<f64>,
}

/// The configured measurement: the patient's chain with the CT lengths, the
/// calibration, limits, the knee coupling curves and the bound, built once.
#[derive(Debug, Clone)]
pub struct Measurer {
    leg: Leg,
    calibration: CtLandmarks,
    /// W's axes in the pelvis body's frame, as a matrix.
    pelvis_body_from_w: Matrix3<f64>,
    limits: JointLimits,
    coupling: KneeCoupling,
    bound: UncertaintyBound,
}

/// What the model makes of one sample's measured points (see [`Measurer::model_side`]).
pub(super) struct ModelSide {
    /// The measured rotations; the translations are zero.
    pub angles: Anatomical,
    /// The model's knee (W).
    pub knee_model: Vector3<f64>,
    /// The model's foot (W).
    pub foot_model: Vector3<f64>,
    /// The knee's prismatic axes z5, z7, z8 (W), as columns.
    pub axes: Matrix3<f64>,
    /// The coupled model's foot (W).
    pub foot_coupled: Vector3<f64>,
}

impl Measurer {
    /// The pipeline of a new leg of `side` with the CT femur and tibia lengths (m); fails if
    /// the leg is invalid.
    pub fn new(
        side: Side,
        femur_length: f64,
        tibia_length: f64,
        calibration: &CtLandmarks,
        limits: &JointLimits,
        coupling: KneeCoupling,
        uncertainty: &UncertaintyInputs,
    ) -> Result<Self, MeasurerError> {
        let leg = Leg::new(side, femur_length, tibia_length)?;
        Ok(Self::from_leg(
            leg,
            calibration,
            limits,
            coupling,
            uncertainty,
        ))
    }

    /// The pipeline of a leg already built (the node builds one leg per parameter set).
    pub fn from_leg(
        leg: Leg,
        calibration: &CtLandmarks,
        limits: &JointLimits,
        coupling: KneeCoupling,
        uncertainty: &UncertaintyInputs,
    ) -> Self {
        let bound = bound(uncertainty, leg.femur_length(), leg.tibia_length());
        Self {
            leg,
            calibration: *calibration,
            pelvis_body_from_w: calibration
                .pelvis_body_from_w
                .to_rotation_matrix()
                .into_inner(),
            limits: *limits,
            coupling,
            bound,
        }
    }

    /// W in the tracking frame: the pelvis body's pose composed with the calibration (the
    /// hip center and W's axes in the pelvis body's frame).
    pub fn tracking_from_w(&self, pelvis: &RigidPose) -> IsometryMatrix3<f64> {
        IsometryMatrix3::from_parts(
            Translation3::from(pelvis.point(&self.calibration.hip_center)),
            Rotation3::from_matrix_unchecked(pelvis.rotation * self.pelvis_body_from_w),
        )
    }

    /// The model's side of a sample from the measured points and directions in W: the six
    /// rotations by the right leg's formulas from the segments' anatomical frames
    /// (docs/model.md §6), the paper's model on them (knee translations zero), and the
    /// coupled foot.
    pub(super) fn model_side(
        &self,
        knee_w: &Vector3<f64>,
        tibia_top_w: &Vector3<f64>,
        foot_w: &Vector3<f64>,
        femur_ml_w: &Vector3<f64>,
        tibia_ml_w: &Vector3<f64>,
    ) -> Result<ModelSide, MeasureError> {
        // The angles, by the right leg's formulas, from the segments' anatomical frames in W
        // (docs/model.md §6).
        let right = |v: Vector3<f64>| self.leg.table().as_right(v);
        let w_from_femur = segment_frame(
            "femur",
            &Vector3::zeros(),
            &right(*knee_w),
            &right(*femur_ml_w),
        )?;
        let w_from_tibia = segment_frame(
            "tibia",
            &right(*tibia_top_w),
            &right(*foot_w),
            &right(*tibia_ml_w),
        )?;
        let (hip_flexion, hip_adduction, hip_rotation) = xyz(&w_from_femur);
        let (a, knee_varus, knee_rotation) = xyz(&(w_from_femur.transpose() * w_from_tibia));
        let knee_flexion = -a;

        let mut angles = Anatomical::STRAIGHT;
        angles.set(Joint::HipFlexion, hip_flexion);
        angles.set(Joint::HipAdduction, hip_adduction);
        angles.set(Joint::HipRotation, hip_rotation);
        angles.set(Joint::KneeFlexion, knee_flexion);
        angles.set(Joint::KneeVarus, knee_varus);
        angles.set(Joint::KneeRotation, knee_rotation);

        // The paper's model: knee translations zero.
        let frames = self.leg.frames(&self.leg.to_dh(&angles));
        let knee_model = frames.knee();
        let foot_model = frames.foot().translation.vector;

        let axis = |i: usize| frames.frames[i].rotation.matrix().column(2).into_owned();
        let axes = Matrix3::from_columns(&[axis(5), axis(7), axis(8)]);
        // The coupled model differs only in q6, q8 and q9, prismatic joints along z5, z7
        // and z8 that turn nothing: every later frame, the foot included, moves by
        // s·z5 + m·z7 + g·z8. No second FK.
        let [s, m, g] = self.coupling.eval(knee_flexion);
        let foot_coupled = foot_model + axes * Vector3::new(s, m, g);

        Ok(ModelSide {
            angles,
            knee_model,
            foot_model,
            axes,
            foot_coupled,
        })
    }

    /// The CT calibration in use.
    pub fn calibration(&self) -> &CtLandmarks {
        &self.calibration
    }

    /// The joint limits measured values are flagged against.
    pub fn limits(&self) -> &JointLimits {
        &self.limits
    }

    /// The paper's uncertainty bound for this patient (docs/model.md §8).
    pub fn bound(&self) -> UncertaintyBound {
        self.bound
    }

    /// The knee coupling curves the coupled model uses.
    pub fn coupling(&self) -> &KneeCoupling {
        &self.coupling
    }

    /// The same measurement with another hip center (pelvis body frame), e.g. a learned one.
    pub fn set_hip_center(&mut self, hip_center: Vector3<f64>) {
        self.calibration.hip_center = hip_center;
    }

    /// The same measurement with other coupling curves (e.g. learned ones).
    pub fn set_coupling(&mut self, coupling: KneeCoupling) {
        self.coupling = coupling;
    }

    /// The foot error (m) of the model fed with the measured angles and the given knee
    /// translations (sliding, medial, gap) instead of zero: with the true translations of
    /// a synthetic session it isolates what the paper's bound is about.
    pub fn foot_error_with_translations(&self, m: &Measurement, translations: [f64; 3]) -> f64 {
        let mut a = m.angles;
        a.set(Joint::KneeSliding, translations[0]);
        a.set(Joint::KneeMedial, translations[1]);
        a.set(Joint::KneeGap, translations[2]);
        let foot = self.leg.foot_pose(&self.leg.to_dh(&a)).translation.vector;
        (foot - m.foot_measured_w).norm()
    }

    /// The segment lengths the three bodies imply under the calibration in use, beside
    /// the configured ones (what [`super::Plausibility::check_lengths`] judges).
    pub fn segment_lengths(
        &self,
        pelvis: &RigidPose,
        femur: &RigidPose,
        tibia: &RigidPose,
    ) -> SegmentLengths {
        let c = &self.calibration;
        let knee = femur.point(&c.condyle_center);
        SegmentLengths {
            femur: (pelvis.point(&c.hip_center) - knee).norm(),
            tibia: (tibia.point(&c.ankle_center) - knee).norm(),
            femur_configured: self.leg.femur_length(),
            tibia_configured: self.leg.tibia_length(),
        }
    }

    /// Measures one synchronized sample.
    ///
    /// The default patient (femur 0.453 m, tibia 0.372 m; its calibration puts the hip
    /// center at the pelvis and femur bodies' origins, the tibia top at the tibia body's,
    /// and W's axes along the pelvis body's): a straight leg, turned and moved as a
    /// whole in the tracking frame, measures all angles zero with the foot 0.825 m below
    /// the hip; the same leg with the tibia swung back by a quarter turn measures
    /// `knee_flexion` π/2 with the foot 0.372 m behind the knee. The model agrees in both.
    ///
    /// ```
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// use std::f64::consts::FRAC_1_SQRT_2 as H;
    /// use leg_dh::measure::RigidPose;
    /// use leg_dh::model::Joint;
    /// use leg_dh::params::LegConfig;
    ///
    /// let measurer = LegConfig::builtin().measurer()?;
    ///
    /// // Straight, all three bodies turned by 90° about z, the hip at (1, 2, 0.5).
    /// let about_z = [0.0, 0.0, H, H]; // x, y, z, w
    /// let pelvis = RigidPose::from_parts("pelvis", [1.0, 2.0, 0.5], about_z)?;
    /// let femur = RigidPose::from_parts("femur", [1.0, 2.0, 0.5], about_z)?;
    /// let tibia = RigidPose::from_parts("tibia", [1.0, 2.0, 0.5 - 0.453], about_z)?;
    /// let m = measurer.measure(&pelvis, &femur, &tibia)?;
    /// for joint in Joint::ALL {
    ///     assert!(m.angles.get(joint).abs() < 1e-9, "{joint:?}");
    /// }
    /// assert!((m.foot_measured - nalgebra::Vector3::new(1.0, 2.0, 0.5 - 0.825)).norm() < 1e-12);
    /// assert!(m.foot_error_norm < 1e-9);
    ///
    /// // Knee flexed 90°: the tibia turned by −90° about x, its ankle along −y
    /// // (posterior) from the knee.
    /// let pelvis = RigidPose::from_parts("pelvis", [0.0; 3], [0.0, 0.0, 0.0, 1.0])?;
    /// let femur = RigidPose::from_parts("femur", [0.0; 3], [0.0, 0.0, 0.0, 1.0])?;
    /// let tibia = RigidPose::from_parts("tibia", [0.0, 0.0, -0.453], [-H, 0.0, 0.0, H])?;
    /// let m = measurer.measure(&pelvis, &femur, &tibia)?;
    /// let flexion = m.angles.get(Joint::KneeFlexion);
    /// assert!((flexion - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
    /// assert!((m.foot_measured - nalgebra::Vector3::new(0.0, -0.372, -0.453)).norm() < 1e-12);
    /// assert!(m.foot_error_norm < 1e-9);
    /// # Ok(())
    /// # }
    /// ```
    pub fn measure(
        &self,
        pelvis: &RigidPose,
        femur: &RigidPose,
        tibia: &RigidPose,
    ) -> Result<Measurement, MeasureError> {
        let c = &self.calibration;
        let tracking_from_w = self.tracking_from_w(pelvis);
        let w_from_tracking = tracking_from_w.inverse();
        let hip_tracking = tracking_from_w.translation.vector;
        let knee_tracking = femur.point(&c.condyle_center);
        let tibia_top_tracking = tibia.point(&c.tibia_top);
        let foot_tracking = tibia.point(&c.ankle_center);
        // Everything in W.
        // Relative to the hip first, then turned: a point near the hip keeps its digits.
        let in_w = |p: Vector3<f64>| w_from_tracking.rotation * (p - hip_tracking);
        let knee_w = in_w(knee_tracking);
        let tibia_top_w = in_w(tibia_top_tracking);
        let foot_w = in_w(foot_tracking);
        let femur_ml_w = w_from_tracking.rotation * femur.direction(&c.femur_ml_axis);
        let tibia_ml_w = w_from_tracking.rotation * tibia.direction(&c.tibia_ml_axis);

        let ModelSide {
            mut angles,
            knee_model,
            foot_model,
            axes,
            foot_coupled,
        } = self.model_side(&knee_w, &tibia_top_w, &foot_w, &femur_ml_w, &tibia_ml_w)?;

        // Measured knee translations in the model's own prismatic axes: sliding along z5,
        // medial along z7, gap along z8. They are orthonormal, so the solve is a transpose.
        let t = axes.transpose() * (tibia_top_w - knee_w);
        angles.set(Joint::KneeSliding, t.x);
        angles.set(Joint::KneeMedial, t.y);
        angles.set(Joint::KneeGap, t.z);

        let mut out_of_limits = [false; JOINT_COUNT];
        for joint in Joint::ALL {
            out_of_limits[joint.index()] = !self.limits.get(joint).contains(angles.get(joint));
        }

        // To the tracking frame.
        let point = |v: Vector3<f64>| tracking_from_w.transform_point(&v.into()).coords;
        let vector = |v: Vector3<f64>| tracking_from_w.rotation * v;
        let knee_error = vector(knee_model - knee_w);
        let foot_error = vector(foot_model - foot_w);
        let foot_error_coupled = vector(foot_coupled - foot_w);
        let foot_error_coupled_norm = foot_error_coupled.norm();
        Ok(Measurement {
            hip: hip_tracking,
            knee_measured: knee_tracking,
            tibia_top_measured: tibia_top_tracking,
            foot_measured: foot_tracking,
            angles,
            out_of_limits,
            knee_model: point(knee_model),
            foot_model: point(foot_model),
            foot_model_coupled: point(foot_coupled),
            knee_error_norm: knee_error.norm(),
            foot_error_norm: foot_error.norm(),
            foot_error_coupled_norm,
            knee_error,
            foot_error,
            foot_error_coupled,
            uncertainty_bound: self.bound.e_max,
            within_bound: foot_error_coupled_norm <= self.bound.e_max,
            knee_measured_w: knee_w,
            foot_measured_w: foot_w,
            knee_model_w: knee_model,
            foot_model_w: foot_model,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracking_from_w_composes_the_pelvis_pose_and_the_calibration() {
        let c = crate::params::LegConfig::builtin();
        let m = c.measurer().unwrap();
        let leg = c.leg().unwrap();
        let foot = leg.foot_pose(&leg.table().straight());
        // A pelvis body at (1, 2, 3), identity rotation and calibration: a translation.
        let p = RigidPose::from_parts("pelvis", [1.0, 2.0, 3.0], [0.0, 0.0, 0.0, 1.0]).unwrap();
        let t = m.tracking_from_w(&p) * foot;
        assert!((t.translation.vector - Vector3::new(1.0, 2.0, 3.0 - 0.825)).norm() < 1e-12);
        // Turned a quarter about z: W's x (lateral) goes to the tracking frame's y.
        let q = std::f64::consts::FRAC_1_SQRT_2;
        let p = RigidPose::from_parts("pelvis", [0.0; 3], [0.0, 0.0, q, q]).unwrap();
        let x = m.tracking_from_w(&p).rotation * Vector3::x();
        assert!((x - Vector3::y()).norm() < 1e-12, "{x}");
    }
}
