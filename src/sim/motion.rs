//! The manoeuvres: slow sinusoids at incommensurate periods for the hip, repeated knee
//! flexion from −5° to 120°, varus and tibial rotation that open only above 10° of
//! flexion, the knee's translations (sliding, medial, gap) as curves of flexion with
//! small medial/lateral and distraction drifts on top, and a pelvis that moves a little
//! on the table. Phases come from the seed; every value is a pure function of time.

use std::f64::consts::TAU;

use nalgebra::{Rotation3, Vector3};

use super::geometry::{rx, ry, rz};
use super::random::Random;

const DEG: f64 = std::f64::consts::PI / 180.0;

/// Knee flexion cycle (s), a surgeon flexing and extending the knee.
pub const KNEE_PERIOD: f64 = 10.0;
/// Least knee flexion of the motion (rad): 5° of hyperextension.
pub const KNEE_FLEXION_MIN: f64 = -5.0 * DEG;
/// Greatest knee flexion of the motion (rad).
pub const KNEE_FLEXION_MAX: f64 = 120.0 * DEG;
/// Varus and knee rotation are zero up to this flexion and fully open 15° later.
pub const LOCKED_BELOW: f64 = 10.0 * DEG;
const OPENING: f64 = 15.0 * DEG;

/// Sliding knots of the true curve (rad, m): the default curve's 14.5 mm at 86.6° and 21 mm at 120°.
const SLIDE_AT: [(f64, f64); 2] = [(86.6 * DEG, 0.0145), (120.0 * DEG, 0.021)];

/// The true anterior tibial translation (m) at knee flexion `f` (rad): the quadratic
/// `a·f + b·f²` through 0 at 0°, 14.5 mm at 86.6° and 21 mm at 120°, zero for `f ≤ 0`.
/// Its own curve, not the model's monotone cubic, so the coupling is tested, not copied.
pub fn true_sliding(f: f64) -> f64 {
    if f <= 0.0 {
        return 0.0;
    }
    let [(f1, s1), (f2, s2)] = SLIDE_AT;
    // Solve a·f1 + b·f1² = s1, a·f2 + b·f2² = s2.
    let b = (s2 / f2 - s1 / f1) / (f2 - f1);
    let a = s1 / f1 - b * f1;
    a * f + b * f * f
}

/// A knee translation (m) as a function of knee flexion (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FlexionCurve {
    /// 0 at every flexion.
    Zero,
    /// [`true_sliding`]: the quadratic through the default curve's 14.5 mm at 86.6° and 21 mm at 120°.
    DefaultSliding,
    /// A raised-cosine ramp, `base + rise·(1 − cos(π·x))/2` with
    /// `x = clamp((f − from)/(to − from), 0, 1)`: `base` up to `from`, `base + rise`
    /// from `to` on, and between them a rise with zero slope at both ends. Not a
    /// polynomial, so a cubic spline only approximates it.
    Ramp {
        /// The value up to `from` (m).
        base: f64,
        /// The total rise (m, negative for a fall).
        rise: f64,
        /// Flexion where the rise starts (rad).
        from: f64,
        /// Flexion where it ends (rad).
        to: f64,
    },
}

impl FlexionCurve {
    /// The translation (m) at knee flexion `f` (rad).
    pub fn at(&self, f: f64) -> f64 {
        match *self {
            Self::Zero => 0.0,
            Self::DefaultSliding => true_sliding(f),
            Self::Ramp {
                base,
                rise,
                from,
                to,
            } => {
                let x = ((f - from) / (to - from)).clamp(0.0, 1.0);
                base + rise * 0.5 * (1.0 - libm::cos(std::f64::consts::PI * x))
            }
        }
    }

    /// The options' check: finite values, `from < to` for a ramp.
    pub(crate) fn check(&self) -> Result<(), String> {
        if let Self::Ramp {
            base,
            rise,
            from,
            to,
        } = *self
        {
            if ![base, rise, from, to].iter().all(|v| v.is_finite()) {
                return Err(format!("ramp values must be finite, got {self:?}"));
            }
            if from >= to {
                return Err(format!(
                    "ramp must rise over an interval (from < to), got from {from} rad, to {to} rad"
                ));
            }
        }
        Ok(())
    }
}

/// The patient's knee as the motion needs it: its three translation curves and the
/// amplitudes of the drifts on top.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Knee {
    /// True anterior tibial translation.
    pub sliding: FlexionCurve,
    /// True medial tibial translation.
    pub medial: FlexionCurve,
    /// True distraction.
    pub gap: FlexionCurve,
    /// Medial drift `medial_drift·sin(…)` (m), period 11.9 s.
    pub medial_drift: f64,
    /// Distraction drift `gap_drift·(1 + sin(…))`, 0 … 2·`gap_drift` (m), period 19.3 s.
    pub gap_drift: f64,
}

impl Default for Knee {
    fn default() -> Self {
        Self {
            sliding: FlexionCurve::DefaultSliding,
            medial: FlexionCurve::Zero,
            gap: FlexionCurve::Zero,
            medial_drift: 0.0005,
            gap_drift: 0.0005,
        }
    }
}

/// 0 below [`LOCKED_BELOW`], 1 from 15° above it, a smoothstep between.
pub fn opening(flexion: f64) -> f64 {
    let x = ((flexion - LOCKED_BELOW) / OPENING).clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// A sinusoid `amp·sin(2π t / period + phase)`.
#[derive(Debug, Clone, Copy)]
struct Wave {
    amp: f64,
    period: f64,
    phase: f64,
}

impl Wave {
    fn new(rng: &mut Random, amp: f64, period: f64) -> Self {
        Self {
            amp,
            period,
            phase: rng.between(0.0, TAU),
        }
    }

    fn at(&self, t: f64) -> f64 {
        self.amp * libm::sin(TAU * t / self.period + self.phase)
    }
}

/// Joint trajectories and pelvis motion of one session.
#[derive(Debug, Clone)]
pub struct Motion {
    hip_flexion: Wave,
    hip_adduction: Wave,
    hip_rotation: Wave,
    varus: Wave,
    knee_rotation: Wave,
    sliding: FlexionCurve,
    medial_curve: FlexionCurve,
    gap_curve: FlexionCurve,
    medial: Wave,
    gap: Wave,
    pelvis_shift: [Wave; 3],
    pelvis_tilt: [Wave; 3],
    /// Hip center in the tracking frame at rest.
    pelvis_origin: Vector3<f64>,
    /// W's axes in the tracking frame at rest.
    pelvis_axes: Rotation3<f64>,
}

impl Motion {
    pub(crate) fn new(rng: &mut Random, knee: &Knee) -> Self {
        let pelvis_origin = Vector3::new(
            rng.between(-0.1, 0.1),
            rng.between(-0.1, 0.1),
            rng.between(1.5, 2.0),
        );
        Self {
            hip_flexion: Wave::new(rng, 30.0 * DEG, 41.3),
            hip_adduction: Wave::new(rng, 10.0 * DEG, 23.7),
            hip_rotation: Wave::new(rng, 15.0 * DEG, 17.9),
            varus: Wave::new(rng, 5.0 * DEG, 7.3),
            knee_rotation: Wave::new(rng, 12.5 * DEG, 13.1),
            sliding: knee.sliding,
            medial_curve: knee.medial,
            gap_curve: knee.gap,
            medial: Wave::new(rng, knee.medial_drift, 11.9),
            gap: Wave::new(rng, knee.gap_drift, 19.3),
            pelvis_shift: [
                Wave::new(rng, 0.003, 53.0),
                Wave::new(rng, 0.003, 61.0),
                Wave::new(rng, 0.002, 47.0),
            ],
            pelvis_tilt: [
                Wave::new(rng, 2.0 * DEG, 59.0),
                Wave::new(rng, 1.5 * DEG, 67.0),
                Wave::new(rng, 2.0 * DEG, 71.0),
            ],
            pelvis_origin,
            pelvis_axes: rng.rotation(),
        }
    }

    /// Anatomical joint values at time `t` (s), canonical order.
    pub fn joints(&self, t: f64) -> [f64; 10] {
        let mid = 0.5 * (KNEE_FLEXION_MAX + KNEE_FLEXION_MIN);
        let half = 0.5 * (KNEE_FLEXION_MAX - KNEE_FLEXION_MIN);
        // Starts straightest (−5°) at t = 0.
        let knee_flexion = mid - half * libm::cos(TAU * t / KNEE_PERIOD);
        let open = opening(knee_flexion);
        [
            0.0,
            // 0° … 60°
            self.hip_flexion.amp + self.hip_flexion.at(t),
            self.hip_adduction.at(t),
            self.hip_rotation.at(t),
            knee_flexion,
            self.sliding.at(knee_flexion),
            open * self.varus.at(t),
            self.medial_curve.at(knee_flexion) + self.medial.at(t),
            // The drift alone is 0 … 1 mm by default.
            self.gap_curve.at(knee_flexion) + (self.gap.amp + self.gap.at(t)),
            // −10° … +15°
            open * (2.5 * DEG + self.knee_rotation.at(t)),
        ]
    }

    /// The model frame W in the tracking frame at time `t`: (hip center, axes).
    pub fn pelvis(&self, t: f64) -> (Vector3<f64>, Rotation3<f64>) {
        let [sx, sy, sz] = self.pelvis_shift;
        let [ax, ay, az] = self.pelvis_tilt;
        let origin = self.pelvis_origin + Vector3::new(sx.at(t), sy.at(t), sz.at(t));
        let axes = self.pelvis_axes * rx(ax.at(t)) * ry(ay.at(t)) * rz(az.at(t));
        (origin, axes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sliding_curve_hits_its_points() {
        assert_eq!(true_sliding(0.0), 0.0);
        assert_eq!(true_sliding(-0.05), 0.0);
        assert!((true_sliding(86.6 * DEG) - 0.0145).abs() < 1e-12);
        assert!((true_sliding(120.0 * DEG) - 0.021).abs() < 1e-12);
        // Monotone over the flexion range.
        let mut last = 0.0;
        for i in 1..=120 {
            let s = true_sliding(i as f64 * DEG);
            assert!(s > last);
            last = s;
        }
    }

    #[test]
    fn ramp_hand_values() {
        let r = FlexionCurve::Ramp {
            base: 1.0,
            rise: 2.0,
            from: 1.0,
            to: 3.0,
        };
        // (1 − cos(π/4))/2 = (1 − √2/2)/2 at a quarter of the way.
        let quarter = 1.0 + 2.0 * (1.0 - 0.5 * 2f64.sqrt()) / 2.0;
        for (f, want) in [
            (-1.0, 1.0),
            (1.0, 1.0),
            (1.5, quarter),
            (2.0, 2.0),
            (3.0, 3.0),
            (9.0, 3.0),
        ] {
            assert!((r.at(f) - want).abs() < 1e-15, "at {f}: {}", r.at(f));
        }
        assert_eq!(FlexionCurve::Zero.at(1.0), 0.0);
        assert_eq!(FlexionCurve::DefaultSliding.at(1.0), true_sliding(1.0));
        let flat = FlexionCurve::Ramp {
            base: 0.0,
            rise: 1.0,
            from: 1.0,
            to: 1.0,
        };
        assert!(flat.check().is_err());
    }

    #[test]
    fn every_joint_stays_inside_the_default_limits() {
        let limits = crate::params::LegConfig::builtin().limits;
        for seed in 0..8 {
            let m = Motion::new(&mut Random::new(seed, 0), &Knee::default());
            for i in 0..20_000 {
                let q = m.joints(i as f64 * 0.0125);
                for j in crate::model::Joint::ALL {
                    let v = q[j.index()];
                    assert!(limits.get(j).contains(v), "seed {seed}: {j} = {v}");
                }
            }
        }
    }

    #[test]
    fn ranges() {
        let m = Motion::new(&mut Random::new(3, 0), &Knee::default());
        for i in 0..20_000 {
            let q = m.joints(i as f64 * 0.0125);
            assert!((0.0..=60.0 * DEG + 1e-12).contains(&q[1]));
            assert!(q[2].abs() <= 10.0 * DEG + 1e-12);
            assert!(q[3].abs() <= 15.0 * DEG + 1e-12);
            assert!((KNEE_FLEXION_MIN - 1e-12..=KNEE_FLEXION_MAX + 1e-12).contains(&q[4]));
            assert!(q[6].abs() <= 5.0 * DEG + 1e-12);
            assert!(q[7].abs() <= 0.0005 + 1e-15);
            assert!((0.0..=0.001 + 1e-15).contains(&q[8]));
            assert!((-10.0 * DEG - 1e-12..=15.0 * DEG + 1e-12).contains(&q[9]));
            if q[4] <= LOCKED_BELOW {
                assert_eq!((q[6], q[9]), (0.0, 0.0));
            }
        }
    }
}
