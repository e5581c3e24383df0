//! Live learning of the patient (`coupling.learn`), without ROS: every measured tracking
//! sample feeds the same estimators `leg_dh calibrate` uses (SCoRE for the hip center,
//! the regularised knee curves with the configured curves as the prior). Nothing here
//! changes a foot target: the estimate only becomes parameters through
//! [`Learner::parameters`], which the node applies through its parameter gate.
//!
//! The knee translations are measured relative to the femoral frame, which hangs from the
//! hip center, so curves learned under one hip center do not fit another. The learner
//! therefore measures every sample itself, with a measurer of its own: once SCoRE
//! determines the hip center (or it moves by more than [`HIP_RESTART`] from the one in
//! use), that measurer takes it and the knee curves are learned again under it, from the
//! last [`REPLAY`] samples kept for this. The estimate that can be applied is always one
//! consistent pair, without waiting for another sweep. The node's own measurement (joint
//! states, /tf, the uncoupled errors) stays on the configured calibration until the
//! estimate is applied; only the coupled error is the learned model's.
//!
//! Outliers (a marker cluster knocked for a moment, a reflection tracked as a marker)
//! would pull a least-squares fit by their full size, so the knee curves take a sample
//! only if its translations are within the parameters' ranges and, once the data
//! determine the curves there, within [`GATE_SIGMAS`] noise levels of the last estimate
//! (see [`KneeCurves::set_gate`]); the rest are counted as outliers. The samples kept for
//! a restart under a new hip center are judged against the same estimate, so a restart
//! takes them out too. SCoRE sees only the pelvis and femur poses, so a tibia outlier
//! cannot reach it. An estimate is applicable only when it lies in the parameters'
//! ranges and its residuals are within [`RESIDUAL_SIGMAS`] noise levels: otherwise the
//! samples it was fitted to do not follow one curve of flexion.

use crate::calibrate::{knot_grid, CalibrationError, HipCenter, KneeCurves, KneeEstimate};
use std::collections::VecDeque;

use crate::measure::uncertainty::UncertaintyInputs;
use crate::measure::{Measurement, Measurer, RigidPose, Sample};
use crate::model::{Anatomical, Joint, KneeCoupling};
use crate::msgs::{Header, KneeCalibration, Point, Time};
use crate::params::{lookup, Value};

/// The flexion a sweep must cover before its curves may be applied (as `calibrate`).
pub const MIN_FLEXION_SPAN_DEG: f64 = 60.0;
/// A learned hip center this far from the one in use restarts the knee curves under it.
pub const HIP_RESTART: f64 = 0.5e-3;
/// Samples kept to learn the knee curves again under a new hip center: 34 s at 120 Hz,
/// a few sweeps of the knee. Allocated once.
pub const REPLAY: usize = 4096;

/// The noise of a measured knee translation (m): the configured CT point error and knee
/// translation error together, `hypot(uncertainty.k_c, uncertainty.k_xz)` (0.64 mm by
/// default), and never below [`MIN_NOISE`].
pub fn translation_noise(u: &UncertaintyInputs) -> f64 {
    u.k_c.hypot(u.k_xz).max(MIN_NOISE)
}

/// Smallest noise level assumed (m): the marker noise of an optical tracker, so a
/// configured error of zero still leaves the gate and the residual check a scale.
pub const MIN_NOISE: f64 = 0.1e-3;

/// A sample farther than this many noise levels from the last estimate is an outlier:
/// 5.1 mm by default, several times what a knee's translations stray from their curve
/// (drifts under 1 mm), a quarter of a 20 mm displaced body.
pub const GATE_SIGMAS: f64 = 8.0;

/// An estimate whose residual RMS (any of the three curves) exceeds this many noise
/// levels (1.9 mm by default) is not applicable.
pub const RESIDUAL_SIGMAS: f64 = 3.0;

/// When more than this fraction of the samples since the last estimate were outliers of
/// the gate, the estimate is what is wrong (the knee moved off it for good): the gate is
/// lifted for one estimate, so the curves can follow the data.
pub const LOCKOUT_FRACTION: f64 = 0.5;

/// The parameter ranges of the three curves: no sample beyond them can be fitted by a
/// curve that could be applied.
fn translation_bounds() -> Result<[f64; 3], String> {
    let bound = |name: &str| {
        let spec = lookup(name).ok_or_else(|| format!("{name}: not in the schema"))?;
        let (lo, hi) = spec
            .kind
            .range()
            .ok_or_else(|| format!("{name}: has no range"))?;
        Ok::<f64, String>(lo.abs().max(hi.abs()))
    };
    Ok([
        bound(KNOT_PARAMS[0])?,
        bound(KNOT_PARAMS[1])?,
        bound(KNOT_PARAMS[2])?,
    ])
}

/// The parameters of the sliding, medial and gap curves, in the order of the curves.
const KNOT_PARAMS: [&str; 3] = [
    "coupling.sliding_knots",
    "coupling.medial_knots",
    "coupling.gap_knots",
];

fn update_knee(knee: &mut KneeCurves, a: &Anatomical) {
    knee.update(
        a.get(Joint::KneeFlexion),
        [
            a.get(Joint::KneeSliding),
            a.get(Joint::KneeMedial),
            a.get(Joint::KneeGap),
        ],
    );
}

/// The live learner: the hip center (SCoRE) and the knee curves, from measured tracking
/// samples, with its own measurer on the hip center in use.
#[derive(Debug)]
pub struct Learner {
    hip: HipCenter,
    knee: KneeCurves,
    /// The hip center the knee curves are being learned under (pelvis body frame).
    hip_in_use: nalgebra::Vector3<f64>,
    /// The configured measurement with `hip_in_use` and the learned curves.
    measurer: Measurer,
    /// The latest samples' pelvis, femur and tibia poses.
    recent: VecDeque<[RigidPose; 3]>,
    /// The knee translations' noise level (m), see [`translation_noise`].
    noise: f64,
    /// Samples offered to the knee curves, and outliers among them, at the last tick.
    offered: u64,
    at_tick: (u64, u64),
}

/// A copy keeps the replay buffer's capacity, so learning never allocates after start.
impl Clone for Learner {
    fn clone(&self) -> Self {
        let mut recent = VecDeque::with_capacity(REPLAY.max(self.recent.len()));
        recent.extend(self.recent.iter().cloned());
        Self {
            hip: self.hip.clone(),
            knee: self.knee.clone(),
            hip_in_use: self.hip_in_use,
            measurer: self.measurer.clone(),
            recent,
            noise: self.noise,
            offered: self.offered,
            at_tick: self.at_tick,
        }
    }
}

impl Learner {
    /// Knots over `measurer`'s knee flexion range; its curves as the prior, learned under
    /// its hip center.
    pub fn new(measurer: &Measurer, uncertainty: &UncertaintyInputs) -> Result<Self, String> {
        let k = measurer.limits().get(Joint::KneeFlexion);
        let knots = knot_grid(k.lower, k.upper);
        let prior_curves = measurer.coupling();
        let prior: [Vec<f64>; 3] =
            std::array::from_fn(|c| knots.iter().map(|x| prior_curves.eval(*x)[c]).collect());
        let bounds = translation_bounds()?;
        let knee = KneeCurves::new(&knots, [&prior[0], &prior[1], &prior[2]])
            .and_then(|k| k.with_bounds(bounds))
            .map_err(|e| e.to_string())?;
        Ok(Self {
            hip: HipCenter::new(),
            knee,
            hip_in_use: measurer.calibration().hip_center,
            measurer: measurer.clone(),
            recent: VecDeque::with_capacity(REPLAY),
            noise: translation_noise(uncertainty),
            offered: 0,
            at_tick: (0, 0),
        })
    }

    /// The radius of the outlier gate (m).
    pub fn gate_radius(&self) -> f64 {
        GATE_SIGMAS * self.noise
    }

    /// The largest residual RMS (m) of an applicable estimate.
    pub fn residual_limit(&self) -> f64 {
        RESIDUAL_SIGMAS * self.noise
    }

    /// Once a second: a hip center SCoRE has moved away from the one in use becomes it, and
    /// the knee curves are learned again under it; then the learned curves join the
    /// learner's measurement.
    pub fn tick(&mut self) -> KneeEstimate {
        if let Ok(h) = self.hip.estimate() {
            if (h.in_pelvis - self.hip_in_use).norm() > HIP_RESTART {
                self.hip_in_use = h.in_pelvis;
                self.measurer.set_hip_center(h.in_pelvis);
                self.knee.reset();
                for [p, f, t] in &self.recent {
                    if let Ok(m) = self.measurer.measure(p, f, t) {
                        update_knee(&mut self.knee, &m.angles);
                    }
                }
            }
        }
        let e = self.knee.estimate();
        if let Ok(c) = KneeCoupling::new(&e.knots, [&e.curves[0], &e.curves[1], &e.curves[2]]) {
            self.measurer.set_coupling(c);
        }
        // The samples since the last tick judge the gate: most of them outliers means
        // the estimate, not the samples, is off.
        let (offered, outliers) = (self.offered, self.knee.outliers());
        let new = offered.saturating_sub(self.at_tick.0);
        let out = outliers.saturating_sub(self.at_tick.1);
        let locked_out = self.knee.has_gate() && out as f64 > LOCKOUT_FRACTION * new as f64;
        self.at_tick = (offered, outliers);
        if locked_out {
            self.knee.clear_gate();
        } else {
            self.knee.set_gate(&e, self.gate_radius());
        }
        e
    }

    /// One tracking sample: measured under the hip center in use and the learned curves
    /// (`None` if that measurement fails), and learned from. O(1), no allocation.
    pub fn update<T>(&mut self, s: &Sample<T>) -> Option<Measurement> {
        self.hip.update(&s.pelvis, &s.femur);
        let m = self.measurer.measure(&s.pelvis, &s.femur, &s.tibia).ok();
        if let Some(m) = &m {
            self.offered += 1;
            update_knee(&mut self.knee, &m.angles);
        }
        if self.recent.len() == REPLAY {
            self.recent.pop_front();
        }
        self.recent.push_back([s.pelvis, s.femur, s.tibia]);
        m
    }

    /// Tracking samples learned from (the knee curves count theirs per knot).
    pub fn samples(&self) -> u64 {
        self.hip.samples()
    }

    /// The knee curves fitted so far, with the data behind them.
    pub fn estimate(&self) -> KneeEstimate {
        self.knee.estimate()
    }

    /// Samples the knee curves refused as outliers since they (re)started.
    pub fn outliers(&self) -> u64 {
        self.knee.outliers()
    }

    /// What applying would set, or why it cannot be applied: not enough motion yet, a
    /// value outside its parameter's range, or residuals above the tracking noise.
    pub fn parameters(&self, e: &KneeEstimate) -> Result<Vec<(String, Value)>, String> {
        self.hip
            .estimate()
            .map_err(|e: CalibrationError| e.to_string())?;
        e.require_coverage(MIN_FLEXION_SPAN_DEG.to_radians())
            .map_err(|e| format!("knee curves (under the learned hip center): {e}"))?;
        let limit = self.residual_limit();
        if let Some((i, rms)) = e
            .rms
            .iter()
            .enumerate()
            .find(|(_, r)| r.is_nan() || **r > limit)
        {
            return Err(format!(
                "knee curves: {} residual RMS {:.2} mm is above {:.2} mm ({RESIDUAL_SIGMAS} × the                  knee translation noise hypot(uncertainty.k_c, uncertainty.k_xz)): the samples                  do not follow one curve of flexion (a body moving on the bone?)",
                KNOT_PARAMS[i],
                1e3 * rms,
                1e3 * limit
            ));
        }
        let hip_in_use = self.hip_in_use;
        let v = |xs: &[f64]| Value::Doubles(xs.to_vec());
        let params = vec![
            (
                "calibration.pelvis.hip_center".to_owned(),
                v(hip_in_use.as_slice()),
            ),
            ("coupling.flexion_knots".into(), v(&e.knots)),
            (KNOT_PARAMS[0].into(), v(&e.curves[0])),
            (KNOT_PARAMS[1].into(), v(&e.curves[1])),
            (KNOT_PARAMS[2].into(), v(&e.curves[2])),
        ];
        for (name, value) in &params {
            // The parameter gate's own check of each value, so what is called applicable
            // is what ~/apply_calibration accepts.
            let spec = lookup(name).ok_or_else(|| format!("{name}: not in the schema"))?;
            spec.check(value)
                .map_err(|why| format!("learned {name} is out of range: {why}"))?;
        }
        Ok(params)
    }

    /// The `leg_msgs/KneeCalibration` of the estimate.
    pub fn message(&self, e: &KneeEstimate, stamp: Time) -> KneeCalibration {
        let hip = self.hip.estimate();
        let status = match self.parameters(e) {
            Ok(_) => String::new(),
            Err(why) => why,
        };
        let (lo, hi) = e.coverage.unwrap_or((f64::NAN, f64::NAN));
        let (valid, center, rms, rom) = match &hip {
            // The one applying would set (the knee curves are learned under it); SCoRE's
            // latest estimate is within HIP_RESTART of it.
            Ok(h) => (true, self.hip_in_use, h.rms_residual, h.range_of_motion),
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
            samples: self.samples(),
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
                x: center.x,
                y: center.y,
                z: center.z,
            },
            hip_rms_residual: rms,
            hip_range_of_motion: rom,
            outliers: self.outliers(),
            applicable: status.is_empty(),
            status,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{Preset, Session, SimOptions};
    use nalgebra::Vector3;

    /// Every 60th sample (1.7 %) is an outlier.
    const EVERY: usize = 60;

    fn session() -> Session {
        Session::new(SimOptions {
            duration: 60.0,
            ..Preset::Unseen.options()
        })
        .unwrap()
    }

    fn rigid(b: &nalgebra::Isometry3<f64>) -> RigidPose {
        let (t, q) = (b.translation.vector, b.rotation);
        RigidPose::from_parts("", [t.x, t.y, t.z], [q.i, q.j, q.k, q.w]).unwrap()
    }

    /// Feeds the session straight to a learner (no plausibility rules), ticking once a
    /// second as the node does; `tibia` may move the tibia pose of sample `i`. The learner
    /// after a last tick, and its estimate.
    fn learn(
        session: &Session,
        tibia: impl Fn(usize, &mut RigidPose, &Measurer),
    ) -> (Learner, KneeEstimate) {
        let config = session.config();
        let measurer = config.measurer().unwrap();
        let mut l = Learner::new(&measurer, &config.uncertainty).unwrap();
        for (i, s) in session.samples().enumerate() {
            if i % 120 == 0 {
                l.tick();
            }
            let [pelvis, femur, mut t] = s.tracked.map(|b| rigid(&b));
            tibia(i, &mut t, &measurer);
            let Ok(measurement) = measurer.measure(&pelvis, &femur, &t) else {
                continue;
            };
            l.update(&Sample {
                stamp_ns: s.stamp_ns,
                frame_id: String::new(),
                pelvis,
                femur,
                tibia: t,
                tags: [(); 3],
                measurement,
            });
        }
        let e = l.tick();
        (l, e)
    }

    /// Largest difference between two estimates' knots (m), over the three curves.
    fn knot_difference(a: &KneeEstimate, b: &KneeEstimate) -> f64 {
        assert_eq!(a.knots, b.knots);
        a.curves
            .iter()
            .zip(&b.curves)
            .flat_map(|(x, y)| x.iter().zip(y).map(|(x, y)| (x - y).abs()))
            .fold(0.0, f64::max)
    }

    fn hip(l: &Learner, e: &KneeEstimate) -> Vector3<f64> {
        let p = l.message(e, Time::default()).hip_center;
        Vector3::new(p.x, p.y, p.z)
    }

    /// The tibia body moved `by` (m) along the direction anterior to its shank: across the
    /// segment, so its implied length hardly changes.
    fn across(t: &mut RigidPose, by: f64, c: &crate::measure::CtLandmarks) {
        let axis = t.point(&c.ankle_center) - t.point(&c.tibia_top);
        let anterior = axis.cross(&t.direction(&c.tibia_ml_axis)).normalize();
        t.position += by * anterior;
    }

    #[test]
    fn outlier_tibia_poses_leave_the_learned_curves_where_the_clean_session_puts_them() {
        let session = session();
        let c = session.config().calibration;
        let (clean_l, clean) = learn(&session, |_, _, _| {});
        assert!(
            clean_l.parameters(&clean).is_ok(),
            "{:?}",
            clean_l.parameters(&clean)
        );
        assert!(clean_l.message(&clean, Time::default()).applicable);

        // 1e8 m off, fed to the learner itself (the plausibility rules would refuse them).
        let far = |i: usize, t: &mut RigidPose, _: &Measurer| {
            if i % EVERY == EVERY / 2 {
                t.position += Vector3::new(1.0, -1.0, 1.0) * 1e8;
            }
        };
        let (far_l, far_e) = learn(&session, far);
        let d = knot_difference(&clean, &far_e);
        assert!(d < 0.5e-3, "1e8 m outliers moved a knot {:.3} mm", d * 1e3);
        assert!(far_l.outliers() > 0);
        assert_eq!(hip(&far_l, &far_e), hip(&clean_l, &clean));
        let msg = far_l.message(&far_e, Time::default());
        assert!(msg.applicable && msg.status.is_empty(), "{}", msg.status);
        assert_eq!(msg.outliers, far_l.outliers());

        // 20 mm across the shank: the plausibility rules pass them.
        let rules = session.config().tracking.plausibility();
        let near = |i: usize, t: &mut RigidPose, _: &Measurer| {
            if i % EVERY == EVERY / 2 {
                across(t, 0.020, &c);
            }
        };
        for (i, s) in session
            .samples()
            .enumerate()
            .skip(EVERY / 2)
            .step_by(EVERY * 7)
        {
            let m = session.config().measurer().unwrap();
            let [p, f, mut t] = s.tracked.map(|b| rigid(&b));
            near(i, &mut t, &m);
            assert_eq!(rules.check_lengths(&m.segment_lengths(&p, &f, &t)), None);
        }
        let (near_l, near_e) = learn(&session, near);
        let d = knot_difference(&clean, &near_e);
        assert!(d < 1e-3, "20 mm outliers moved a knot {:.3} mm", d * 1e3);
        assert!(near_l.outliers() > 0);
        assert_eq!(hip(&near_l, &near_e), hip(&clean_l, &clean));
        assert!(near_l.message(&near_e, Time::default()).applicable);
    }

    #[test]
    fn an_estimate_out_of_range_or_with_inconsistent_residuals_is_not_applicable() {
        let session = session();
        let c = session.config().calibration;
        let (l, e) = learn(&session, |_, _, _| {});
        assert!(l.parameters(&e).is_ok());
        // Within 3 noise levels (1.9 mm with the default k_c, k_xz): applicable.
        let limit = 3.0 * 0.0003f64.hypot(0.00056);
        assert!((l.residual_limit() - limit).abs() < 1e-15);
        assert!(e.rms.iter().all(|r| *r < limit), "{:?}", e.rms);

        let mut wide = e.clone();
        let last = wide.curves[0].len() - 1;
        wide.curves[0][last] = 0.051;
        let why = l.parameters(&wide).unwrap_err();
        assert!(
            why.contains("coupling.sliding_knots") && why.contains("out of range"),
            "{why}"
        );
        let msg = l.message(&wide, Time::default());
        assert!(!msg.applicable && msg.status == why);

        let mut noisy = e.clone();
        noisy.rms[1] = 2e-3;
        let why = l.parameters(&noisy).unwrap_err();
        assert!(
            why.contains("coupling.medial_knots residual RMS 2.00 mm"),
            "{why}"
        );

        // A session whose tibia body jumps 4 mm back and forth across the shank every
        // sample: within the gate, so taken, but 4 mm from any one curve of flexion.
        let (l, e) = learn(&session, |i, t, _| {
            across(t, if i % 2 == 0 { 0.004 } else { -0.004 }, &c)
        });
        assert!(e.rms.iter().any(|r| *r > limit), "{:?}", e.rms);
        let msg = l.message(&e, Time::default());
        assert!(!msg.applicable, "{msg:?}");
        assert!(msg.status.contains("residual RMS"), "{}", msg.status);
    }
}
