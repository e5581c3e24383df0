//! Live learning of the patient (`coupling.learn`), without ROS: every measured tracking
//! sample feeds the same estimators `leg_dh calibrate` uses (SCoRE for the hip centre,
//! the regularised knee curves with the configured curves as the prior). Nothing here
//! changes a foot target: the estimate only becomes parameters through
//! [`Learner::parameters`], which the node applies through its parameter gate.
//!
//! The knee curves are learned with the configured hip centre (the one the measurement
//! runs with). Applying moves both; learning then starts again over the new model, so a
//! further sweep refines the curves under the new hip centre.

use crate::calibrate::{knot_grid, CalibrationError, HipCentre, KneeCurves, KneeEstimate};
use crate::config::LegConfig;
use crate::measure::Sample;
use crate::model::{Joint, KneeCoupling};
use crate::msgs::{Header, KneeCalibration, Point, Time};
use crate::params::Value;

/// The flexion a sweep must cover before its curves may be applied (as `calibrate`).
pub const MIN_FLEXION_SPAN_DEG: f64 = 60.0;

#[derive(Debug)]
pub struct Learner {
    hip: HipCentre,
    knee: KneeCurves,
}

impl Learner {
    /// Knots over the configured knee flexion range; the configured curves as the prior.
    pub fn new(config: &LegConfig) -> Result<Self, String> {
        let k = config.limits.get(Joint::KneeFlexion);
        let knots = knot_grid(k.lower, k.upper);
        let prior_curves = config.knee_coupling().map_err(|e| e.to_string())?;
        let prior: [Vec<f64>; 3] =
            std::array::from_fn(|c| knots.iter().map(|x| prior_curves.eval(*x)[c]).collect());
        let knee = KneeCurves::new(&knots, [&prior[0], &prior[1], &prior[2]])
            .map_err(|e| e.to_string())?;
        Ok(Self {
            hip: HipCentre::new(),
            knee,
        })
    }

    /// One measured sample: O(1), no allocation.
    pub fn update<T>(&mut self, s: &Sample<T>) {
        self.hip.update(&s.pelvis, &s.femur);
        let a = &s.measurement.angles;
        self.knee.update(
            a.get(Joint::KneeFlexion),
            [
                a.get(Joint::KneeSliding),
                a.get(Joint::KneeMedial),
                a.get(Joint::KneeGap),
            ],
        );
    }

    pub fn samples(&self) -> u64 {
        self.knee.samples()
    }

    /// The learned curves, once any sample has been seen.
    pub fn coupling(&self, e: &KneeEstimate) -> Option<KneeCoupling> {
        (e.samples > 0)
            .then(|| KneeCoupling::new(&e.knots, [&e.curves[0], &e.curves[1], &e.curves[2]]).ok())
            .flatten()
    }

    pub fn estimate(&self) -> KneeEstimate {
        self.knee.estimate()
    }

    /// What applying would set, or why it cannot be applied yet.
    pub fn parameters(&self, e: &KneeEstimate) -> Result<Vec<(String, Value)>, String> {
        let hip = self
            .hip
            .estimate()
            .map_err(|e: CalibrationError| format!("hip centre: {e}"))?;
        e.require_coverage(MIN_FLEXION_SPAN_DEG.to_radians())
            .map_err(|e| format!("knee curves: {e}"))?;
        let v = |xs: &[f64]| Value::Doubles(xs.to_vec());
        Ok(vec![
            (
                "calibration.pelvis.hip_center".into(),
                v(hip.in_pelvis.as_slice()),
            ),
            ("coupling.flexion_knots".into(), v(&e.knots)),
            ("coupling.sliding_knots".into(), v(&e.curves[0])),
            ("coupling.medial_knots".into(), v(&e.curves[1])),
            ("coupling.gap_knots".into(), v(&e.curves[2])),
        ])
    }

    /// The `leg_msgs/KneeCalibration` of the estimate.
    pub fn message(&self, e: &KneeEstimate, stamp: Time) -> KneeCalibration {
        let hip = self.hip.estimate();
        let status = match self.parameters(e) {
            Ok(_) => String::new(),
            Err(why) => why,
        };
        let (lo, hi) = e.coverage.unwrap_or((f64::NAN, f64::NAN));
        let (valid, centre, rms, rom) = match &hip {
            Ok(h) => (true, h.in_pelvis, h.rms_residual, h.range_of_motion),
            Err(_) => (
                false,
                nalgebra::Vector3::repeat(f64::NAN),
                f64::NAN,
                self.hip.range_of_motion(),
            ),
        };
        KneeCalibration {
            header: Header {
                stamp,
                frame_id: String::new(),
            },
            samples: e.samples,
            flexion_knots: e.knots.clone(),
            sliding_knots: e.curves[0].clone(),
            medial_knots: e.curves[1].clone(),
            gap_knots: e.curves[2].clone(),
            knot_samples: e.per_knot_samples.clone(),
            prior_only: e.prior_only.clone(),
            flexion_covered_min: lo,
            flexion_covered_max: hi,
            sliding_rms: e.rms[0],
            medial_rms: e.rms[1],
            gap_rms: e.rms[2],
            hip_center_valid: valid,
            hip_center: Point {
                x: centre.x,
                y: centre.y,
                z: centre.z,
            },
            hip_rms_residual: rms,
            hip_range_of_motion: rom,
            status,
        }
    }
}
