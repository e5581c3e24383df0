//! A synthetic cadaver session: a ground-truth right leg moved through surgical
//! manoeuvres, tracked by three rigid bodies with marker noise, calibrated with a fixed
//! CT error, written as a ROS 2 MCAP bag plus its parameter file.
//!
//! The leg is built from elementary rotations ([`geometry`]), never from the kinematics
//! of [`crate::model`] (only its canonical joint names are shared), so measuring a
//! simulated session checks the model rather than echoing it. Otherwise only
//! [`crate::params`] (the patient) and [`crate::bag`] are used.
//!
//! Frames: the tracking frame (`frame_id` [`TRACKING_FRAME`]) is the fixed world of the
//! camera. The model frame W (hip center; x lateral, y anterior, z superior) moves a
//! little in it with the pelvis. Each rigid body sits on its segment at a fixed random
//! offset (several cm, tens of degrees): pelvis on W, femur on the femur segment frame
//! (origin H, axes `R_W·R_femur`), tibia on the tibia segment frame (origin P, axes
//! `R_W·R_tibia`). The calibration gives, in each body's own frame, what CT would: the
//! hip center and W's axes, the condyle center and femoral lateral axis, the tibia top,
//! ankle center and tibial lateral axis — each point off by 0.2–0.3 mm in a fixed random
//! direction across its segment, each axis by ~0.1°, and the CT lengths 0.4 mm longer
//! than the truth.
//!
//! The [`Patient`] sets what the written parameter file does not know: the knee's true
//! translation curves and a CT hip-center error of its own. [`Patient::default`] is the
//! patient the defaults describe; [`Preset::Unseen`] is one they do not.

pub mod geometry;
pub mod motion;
mod random;

use std::path::{Path, PathBuf};
use std::str::FromStr;

use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::bag::{BagError, BagWriter, Header, JointState, PointStamped, PoseStamped};
use crate::measure::CtLandmarks;
use crate::model::JOINT_NAMES;
use crate::msgs::Point;
use crate::params::LegConfig;
use geometry::{leg_pose, LegPose};
use motion::{FlexionCurve, Knee, Motion};
use random::Random;

/// `frame_id` of every tracked pose and ground-truth point.
pub const TRACKING_FRAME: &str = "tracking";
/// Ground truth: anatomical joint values (rad, m), canonical names, body_align = 0.
pub const JOINT_STATES_TOPIC: &str = "/ground_truth/joint_states";
/// Ground truth: condyle center K in the tracking frame.
pub const KNEE_TOPIC: &str = "/ground_truth/knee";
/// Ground truth: ankle center F in the tracking frame.
pub const FOOT_TOPIC: &str = "/ground_truth/foot";
/// Ground truth: tibia top P in the tracking frame.
pub const TIBIA_TOP_TOPIC: &str = "/ground_truth/tibia_top";

/// The paper's session: 3.58 min at 120 Hz.
pub const DEFAULT_DURATION: f64 = 214.8;
/// Tracking rate (Hz) of the paper's session.
pub const DEFAULT_RATE: f64 = 120.0;
/// The first stamp (ns since the epoch); log time = stamp for every message.
pub const DEFAULT_START_NS: i64 = 1_700_000_000_000_000_000;
/// More samples than this is a typo, not a session (≈ 23 h at 120 Hz).
pub const MAX_SAMPLES: usize = 10_000_000;
/// Fastest rate (Hz): stamps are whole nanoseconds, and a step of at least 1 µs keeps
/// them strictly increasing after rounding, as the bag's log times must be.
pub const MAX_RATE: f64 = 1e6;
/// The last instant a ROS 2 header holds (int32 seconds: 2038-01-19T03:14:07.999999999Z);
/// later stamps would all clamp to it.
pub const MAX_STAMP_NS: i64 = i32::MAX as i64 * 1_000_000_000 + 999_999_999;
/// A CT hip-center error above this (m) is a unit mistake, not a registration error.
pub const MAX_HIP_CENTER_ERROR: f64 = 0.1;

/// Marker noise per tracked pose and axis (1σ): 0.05 mm, 0.01°.
const POSITION_NOISE: f64 = 0.05e-3;
const ROTATION_NOISE: f64 = 0.01 * std::f64::consts::PI / 180.0;
/// CT point error magnitude range (m) and axis tilt range (rad).
const CT_POINT_ERROR: (f64, f64) = (0.2e-3, 0.3e-3);
const CT_AXIS_ERROR: (f64, f64) = (0.05 * DEG, 0.15 * DEG);
/// CT segment lengths exceed the truth by this (m).
const CT_LENGTH_ERROR: f64 = 0.4e-3;
const DEG: f64 = std::f64::consts::PI / 180.0;

#[derive(Debug, thiserror::Error)]
/// Why a session could not be simulated or written.
pub enum SimError {
    /// An option is out of range.
    #[error("{name}: {reason}")]
    InvalidOption {
        /// The option, by its field name (e.g. `duration`).
        name: &'static str,
        /// What is wrong with its value.
        reason: String,
    },
    #[error(transparent)]
    /// The bag could not be written.
    Bag(#[from] BagError),
    #[error("{path}: {source}")]
    /// The parameter file could not be written.
    Io {
        /// The file.
        path: String,
        /// The operating system's error.
        source: std::io::Error,
    },
}

/// The simulated patient beyond its lengths: the knee's true translations and the CT
/// hip-center error. `Default` is the patient the defaults describe.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Patient {
    /// True knee_sliding, knee_medial, knee_gap as curves of knee flexion, plus drifts.
    pub knee: Knee,
    /// The CT hip center's error in W's axes (m: lateral, anterior, superior), written
    /// into the parameter file's `calibration.pelvis.hip_center` in place of the small
    /// random error every CT landmark gets. The true hip center stays where it is.
    pub hip_center_error: Option<Vector3<f64>>,
}

/// Unseen patient: a taller leg whose knee slides up to 27 mm (not the default curve's
/// 21 mm). Its true femur length L4 (m).
pub const UNSEEN_FEMUR_LENGTH: f64 = 0.478;
/// True tibia length L10 (m) of the unseen patient.
pub const UNSEEN_TIBIA_LENGTH: f64 = 0.391;

impl Patient {
    /// A patient the defaults do not describe: sliding peaks at 27 mm by 105° and stays
    /// flat beyond, medial translation rises to 1.5 mm, distraction from 1 to 2 mm, and a
    /// CT hip center (3, −4, 2) mm off (5.4 mm).
    pub fn unseen() -> Self {
        Self {
            knee: Knee {
                sliding: FlexionCurve::Ramp {
                    base: 0.0,
                    rise: 0.027,
                    from: 0.0,
                    to: 105.0 * DEG,
                },
                medial: FlexionCurve::Ramp {
                    base: 0.0,
                    rise: 0.0015,
                    from: 15.0 * DEG,
                    to: 110.0 * DEG,
                },
                gap: FlexionCurve::Ramp {
                    base: 0.001,
                    rise: 0.001,
                    from: 0.0,
                    to: 120.0 * DEG,
                },
                // Smaller than the default's 0.5 mm so curve + drift stay inside the
                // default limits (medial ±2 mm, gap 0 … 3 mm).
                medial_drift: 0.0003,
                gap_drift: 0.0003,
            },
            hip_center_error: Some(Vector3::new(0.003, -0.004, 0.002)),
        }
    }

    /// One line for the parameter file's header.
    fn describe(&self) -> String {
        let k = &self.knee;
        let hip = match self.hip_center_error {
            Some(e) => format!(
                "({}, {}, {}) mm in W ({:.2} mm)",
                mm(e.x),
                mm(e.y),
                mm(e.z),
                e.norm() * 1e3
            ),
            None => format!(
                "{}–{} mm in a random direction, as every CT landmark",
                mm(CT_POINT_ERROR.0),
                mm(CT_POINT_ERROR.1)
            ),
        };
        format!(
            "true knee_sliding {}; knee_medial {} + drift ±{} mm; knee_gap {} + drift 0–{} mm; \
             CT hip-center error {hip}",
            describe_curve(&k.sliding),
            describe_curve(&k.medial),
            mm(k.medial_drift),
            describe_curve(&k.gap),
            mm(2.0 * k.gap_drift),
        )
    }

    fn check(&self) -> Result<(), SimError> {
        let k = &self.knee;
        for (name, curve) in [
            ("sliding", &k.sliding),
            ("medial", &k.medial),
            ("gap", &k.gap),
        ] {
            curve
                .check()
                .map_err(|reason| SimError::InvalidOption { name, reason })?;
        }
        for (name, v) in [("medial_drift", k.medial_drift), ("gap_drift", k.gap_drift)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(SimError::InvalidOption {
                    name,
                    reason: format!("must be a non-negative amplitude in metres, got {v}"),
                });
            }
        }
        if let Some(e) = self.hip_center_error {
            if !(e.iter().all(|v| v.is_finite()) && e.norm() <= MAX_HIP_CENTER_ERROR) {
                return Err(SimError::InvalidOption {
                    name: "hip_center_error",
                    reason: format!(
                        "must be finite and at most {} mm long, got ({}, {}, {}) mm",
                        mm(MAX_HIP_CENTER_ERROR),
                        mm(e.x),
                        mm(e.y),
                        mm(e.z)
                    ),
                });
            }
        }
        Ok(())
    }
}

fn describe_curve(c: &FlexionCurve) -> String {
    match *c {
        FlexionCurve::Zero => "0".into(),
        FlexionCurve::DefaultSliding => {
            "default quadratic (14.5 mm at 86.6°, 21 mm at 120°)".into()
        }
        FlexionCurve::Ramp {
            base,
            rise,
            from,
            to,
        } => format!(
            "{} mm + {} mm raised-cosine ramp over {}–{}° flexion",
            mm(base),
            mm(rise),
            round6(from / DEG),
            round6(to / DEG)
        ),
    }
}

/// Metres as millimetres for a header: 0.003 m is "3", not "3.0000000000000004".
fn mm(m: f64) -> f64 {
    round6(m * 1e3)
}

fn round6(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

/// The named patients of `leg_dh simulate --patient`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    /// The patient the defaults describe (the session every figure comes from).
    Default,
    /// [`Patient::unseen`] with [`UNSEEN_FEMUR_LENGTH`] and [`UNSEEN_TIBIA_LENGTH`].
    Unseen,
}

impl Preset {
    /// Every preset.
    pub const ALL: [Preset; 2] = [Preset::Default, Preset::Unseen];

    /// The preset's name on the command line (`default`, `unseen`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Default => "default",
            Self::Unseen => "unseen",
        }
    }

    /// Default options with this patient's lengths and [`Patient`].
    pub fn options(self) -> SimOptions {
        match self {
            Self::Default => SimOptions::default(),
            Self::Unseen => SimOptions {
                femur_length: UNSEEN_FEMUR_LENGTH,
                tibia_length: UNSEEN_TIBIA_LENGTH,
                patient: Patient::unseen(),
                ..SimOptions::default()
            },
        }
    }
}

impl FromStr for Preset {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| format!("unknown patient {s:?}; one of: default, unseen"))
    }
}

/// What to simulate.
#[derive(Debug, Clone, PartialEq)]
pub struct SimOptions {
    /// Picks the patient set-up (offsets, CT error, phases) and the noise.
    pub seed: u64,
    /// Seconds; the sample count is `round(duration · rate)`.
    pub duration: f64,
    /// Hz.
    pub rate: f64,
    /// True femur length L4 (m); the config gets it + 0.4 mm.
    pub femur_length: f64,
    /// True tibia length L10 (m); the config gets it + 0.4 mm.
    pub tibia_length: f64,
    /// The rest of the true patient and its CT hip-center error.
    pub patient: Patient,
    /// The first sample's stamp (ns since the epoch).
    pub start_ns: i64,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self {
            seed: 1,
            duration: DEFAULT_DURATION,
            rate: DEFAULT_RATE,
            femur_length: 0.453,
            tibia_length: 0.372,
            patient: Patient::default(),
            start_ns: DEFAULT_START_NS,
        }
    }
}

/// A rigid frame: `origin` and `axes` in its parent.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Frame {
    origin: Vector3<f64>,
    axes: Rotation3<f64>,
}

impl Frame {
    fn then(&self, child: &Frame) -> Frame {
        Frame {
            origin: self.origin + self.axes * child.origin,
            axes: self.axes * child.axes,
        }
    }

    /// A point given in the parent, in this frame.
    fn local(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.axes.inverse() * (p - self.origin)
    }

    fn isometry(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::from(self.origin),
            canonical(UnitQuaternion::from_rotation_matrix(&self.axes)),
        )
    }
}

/// The quaternion with w ≥ 0 (both signs are the same rotation; one is written).
fn canonical(q: UnitQuaternion<f64>) -> UnitQuaternion<f64> {
    if q.w < 0.0 {
        UnitQuaternion::new_unchecked(-q.into_inner())
    } else {
        q
    }
}

/// The exact state of the leg at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct Truth {
    /// Anatomical joint values, canonical order ([`crate::model::JOINT_NAMES`]).
    pub joints: [f64; 10],
    /// The leg in W.
    pub leg: LegPose,
    /// W in the tracking frame (origin = hip center H).
    pub model_frame: Isometry3<f64>,
    /// K, P, F in the tracking frame.
    pub knee: Vector3<f64>,
    /// K, the condyle center, in the tracking frame (m).
    pub tibia_top: Vector3<f64>,
    /// P, the tibia top, in the tracking frame (m).
    pub foot: Vector3<f64>,
    /// Noise-free rigid-body poses (pelvis, femur, tibia) in the tracking frame.
    pub bodies: [Isometry3<f64>; 3],
}

/// One sample as tracked: the truth and the noisy rigid-body poses.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Position in the session, from 0.
    pub index: usize,
    /// The sample's stamp and log time (ns since the epoch).
    pub stamp_ns: i64,
    /// The exact leg at the sample's time.
    pub truth: Truth,
    /// Tracked poses (pelvis, femur, tibia) in the tracking frame, marker noise added.
    pub tracked: [Isometry3<f64>; 3],
}

/// A seeded session: patient set-up, CT calibration and motion.
#[derive(Debug, Clone)]
pub struct Session {
    options: SimOptions,
    count: usize,
    motion: Motion,
    /// Rigid bodies in their segment frames: pelvis in W, femur, tibia.
    offsets: [Frame; 3],
    config: LegConfig,
}

impl Session {
    /// A session of `options`, checked (lengths, rate, duration, patient).
    pub fn new(options: SimOptions) -> Result<Self, SimError> {
        let count = sample_count(&options)?;
        for (name, v) in [
            ("femur_length", options.femur_length),
            ("tibia_length", options.tibia_length),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(SimError::InvalidOption {
                    name,
                    reason: format!("must be a positive length in metres, got {v}"),
                });
            }
        }
        options.patient.check()?;
        let mut rng = Random::new(options.seed, 0);
        let motion = Motion::new(&mut rng, &options.patient.knee);
        let mut offset = |base: Vector3<f64>| Frame {
            origin: base
                + Vector3::new(
                    rng.between(-0.03, 0.03),
                    rng.between(-0.03, 0.03),
                    rng.between(-0.03, 0.03),
                ),
            axes: rng.rotation_by(20.0 * DEG, 60.0 * DEG),
        };
        let offsets = [
            offset(Vector3::new(0.10, 0.06, 0.08)),
            offset(Vector3::new(0.05, 0.04, -0.20)),
            offset(Vector3::new(0.04, 0.05, -0.12)),
        ];
        let config = calibrated_config(&options, &offsets, &mut rng);
        Ok(Self {
            options,
            count,
            motion,
            offsets,
            config,
        })
    }

    /// The options the session was made from.
    pub fn options(&self) -> &SimOptions {
        &self.options
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.count
    }

    /// True for a session of no samples.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// The parameter file of the session: the CT calibration and CT lengths.
    pub fn config(&self) -> &LegConfig {
        &self.config
    }

    /// Seconds since the start of sample `i`.
    pub fn time(&self, i: usize) -> f64 {
        i as f64 / self.options.rate
    }

    /// Stamp of sample `i` (ns since the epoch).
    pub fn stamp_ns(&self, i: usize) -> i64 {
        self.options.start_ns + (i as f64 * 1e9 / self.options.rate).round() as i64
    }

    /// The exact leg at time `t` (s since the start).
    pub fn truth(&self, t: f64) -> Truth {
        let joints = self.motion.joints(t);
        let leg = leg_pose(
            &joints,
            self.options.femur_length,
            self.options.tibia_length,
        );
        let (origin, axes) = self.motion.pelvis(t);
        let w = Frame { origin, axes };
        let femur = w.then(&Frame {
            origin: Vector3::zeros(),
            axes: leg.femur,
        });
        let tibia = w.then(&Frame {
            origin: leg.tibia_top,
            axes: leg.tibia,
        });
        let [p, f, t] = &self.offsets;
        Truth {
            joints,
            leg,
            model_frame: w.isometry(),
            knee: origin + axes * leg.knee,
            tibia_top: origin + axes * leg.tibia_top,
            foot: origin + axes * leg.foot,
            bodies: [
                w.then(p).isometry(),
                femur.then(f).isometry(),
                tibia.then(t).isometry(),
            ],
        }
    }

    /// Every sample in order, with marker noise from the seed's noise stream.
    pub fn samples(&self) -> impl Iterator<Item = Sample> + '_ {
        let mut noise = Random::new(self.options.seed, 1);
        (0..self.count).map(move |i| {
            let truth = self.truth(self.time(i));
            let tracked = truth.bodies.map(|b| {
                let jitter = geometry::axis_angle(&noise.gaussian3(ROTATION_NOISE));
                let shift = noise.gaussian3(POSITION_NOISE);
                let axes = b.rotation.to_rotation_matrix() * jitter;
                Frame {
                    origin: b.translation.vector + shift,
                    axes,
                }
                .isometry()
            });
            Sample {
                index: i,
                stamp_ns: self.stamp_ns(i),
                truth,
                tracked,
            }
        })
    }

    /// Writes the bag: tracked poses on the configured tracking topics, ground truth on
    /// [`JOINT_STATES_TOPIC`], [`KNEE_TOPIC`], [`FOOT_TOPIC`], [`TIBIA_TOP_TOPIC`]; one
    /// header stamp per sample, log time = stamp.
    pub fn write_bag(&self, path: &Path) -> Result<(), SimError> {
        let mut w = BagWriter::create(path)?;
        // Recorded as a node in the root namespace names them.
        let tracking = self.config.tracking.bag_topics();
        let bodies = [
            w.add_topic::<PoseStamped>(&tracking.pelvis)?,
            w.add_topic::<PoseStamped>(&tracking.femur)?,
            w.add_topic::<PoseStamped>(&tracking.tibia)?,
        ];
        let joints = w.add_topic::<JointState>(JOINT_STATES_TOPIC)?;
        let points = [
            w.add_topic::<PointStamped>(KNEE_TOPIC)?,
            w.add_topic::<PointStamped>(FOOT_TOPIC)?,
            w.add_topic::<PointStamped>(TIBIA_TOP_TOPIC)?,
        ];
        let names: Vec<String> = JOINT_NAMES.iter().map(|n| n.to_string()).collect();
        let mut joint_state = JointState {
            name: names,
            ..JointState::default()
        };
        for s in self.samples() {
            let header = Header::from_nanos(s.stamp_ns, TRACKING_FRAME);
            // start_ns ≥ 0 is checked by Session::new; stamps only grow from it.
            let log = u64::try_from(s.stamp_ns).unwrap_or(0);
            for (topic, pose) in bodies.iter().zip(&s.tracked) {
                let q = pose.rotation;
                let t = pose.translation.vector;
                let msg = PoseStamped::new(header.clone(), [t.x, t.y, t.z], [q.i, q.j, q.k, q.w]);
                w.write(*topic, log, &msg)?;
            }
            joint_state.header = Header::from_nanos(s.stamp_ns, "");
            joint_state.position = s.truth.joints.to_vec();
            w.write(joints, log, &joint_state)?;
            let truth = [s.truth.knee, s.truth.foot, s.truth.tibia_top];
            for (topic, p) in points.iter().zip(truth) {
                let msg = PointStamped {
                    header: header.clone(),
                    point: Point {
                        x: p.x,
                        y: p.y,
                        z: p.z,
                    },
                };
                w.write(*topic, log, &msg)?;
            }
        }
        w.finish()?;
        Ok(())
    }
}

fn sample_count(o: &SimOptions) -> Result<usize, SimError> {
    if !(o.duration.is_finite() && o.duration > 0.0) {
        return Err(SimError::InvalidOption {
            name: "duration",
            reason: format!("must be a positive number of seconds, got {}", o.duration),
        });
    }
    if !(o.rate.is_finite() && o.rate > 0.0) {
        return Err(SimError::InvalidOption {
            name: "rate",
            reason: format!("must be a positive rate in Hz, got {}", o.rate),
        });
    }
    if o.rate > MAX_RATE {
        return Err(SimError::InvalidOption {
            name: "rate",
            reason: format!(
                "{} Hz is above {MAX_RATE} Hz: samples under 1 µs apart could share a \
                 nanosecond stamp, and bag stamps must strictly increase",
                o.rate
            ),
        });
    }
    if o.start_ns < 0 {
        return Err(SimError::InvalidOption {
            name: "start_ns",
            reason: format!(
                "stamps are the MCAP log times and must not be negative, got {}",
                o.start_ns
            ),
        });
    }
    let n = (o.duration * o.rate).round();
    if n < 1.0 || n > MAX_SAMPLES as f64 {
        return Err(SimError::InvalidOption {
            name: "duration",
            reason: format!(
                "{} s at {} Hz is {n} samples; 1 to {MAX_SAMPLES} are simulated",
                o.duration, o.rate
            ),
        });
    }
    // The last stamp as Session::stamp_ns computes it, in integers (f64 steps are
    // 256 ns there); this also catches a start_ns already past the limit.
    let last = o
        .start_ns
        .checked_add(((n - 1.0) * 1e9 / o.rate).round() as i64)
        .filter(|l| *l <= MAX_STAMP_NS);
    if last.is_none() {
        return Err(SimError::InvalidOption {
            name: "duration",
            reason: format!(
                "{} samples from {} ns end past 2038-01-19T03:14:07Z, the last instant a \
                 ROS 2 header's int32 seconds hold; later stamps would collide",
                n, o.start_ns
            ),
        });
    }
    Ok(n as usize)
}

/// The CT calibration: exact body-frame points and axes, then the fixed CT error.
fn calibrated_config(o: &SimOptions, offsets: &[Frame; 3], rng: &mut Random) -> LegConfig {
    // Each point error lies across its segment's long axis (z of W for the hip center,
    // the straight-leg femoral axis): an error along the axis would act as a length
    // error, which CT_LENGTH_ERROR alone models, so the knee error's median stays near
    // the paper's 0.38–0.45 mm for every seed instead of 0.1–0.6 mm.
    let mut point = |body: &Frame, p: Vector3<f64>| {
        let across = loop {
            let v = rng.unit_vector();
            let v = Vector3::new(v.x, v.y, 0.0);
            if v.norm() > 1e-3 {
                break v.normalize();
            }
        };
        let error = across * rng.between(CT_POINT_ERROR.0, CT_POINT_ERROR.1);
        body.local(&p) + body.axes.inverse() * error
    };
    let [pelvis, femur, tibia] = offsets;
    let hip_center = point(pelvis, Vector3::zeros());
    // Drawn above in either case, so every other landmark keeps its error.
    let hip_center = match o.patient.hip_center_error {
        Some(e) => pelvis.local(&Vector3::zeros()) + pelvis.axes.inverse() * e,
        None => hip_center,
    };
    let condyle_center = point(femur, Vector3::new(0.0, 0.0, -o.femur_length));
    let tibia_top = point(tibia, Vector3::zeros());
    let ankle_center = point(tibia, Vector3::new(0.0, 0.0, -o.tibia_length));
    let mut tilt = || rng.rotation_by(CT_AXIS_ERROR.0, CT_AXIS_ERROR.1);
    let model_frame = tilt() * pelvis.axes.inverse();
    let femur_ml_axis = tilt() * (femur.axes.inverse() * Vector3::x());
    let tibia_ml_axis = tilt() * (tibia.axes.inverse() * Vector3::x());

    let mut c = LegConfig::builtin();
    c.femur_length = o.femur_length + CT_LENGTH_ERROR;
    c.tibia_length = o.tibia_length + CT_LENGTH_ERROR;
    c.calibration = CtLandmarks {
        hip_center,
        pelvis_body_from_w: canonical(UnitQuaternion::from_rotation_matrix(&model_frame)),
        condyle_center,
        femur_ml_axis,
        tibia_top,
        ankle_center,
        tibia_ml_axis,
    };
    c
}

/// The parameter file beside a bag: `session.mcap` → `session.yaml`.
pub fn config_path(bag: &Path) -> PathBuf {
    bag.with_extension("yaml")
}

/// What [`simulate`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct SimReport {
    /// Samples written.
    pub samples: usize,
    /// The bag written.
    pub bag: PathBuf,
    /// The parameter file written beside it.
    pub config: PathBuf,
}

/// Simulates a session and writes the bag at `bag` and its parameter file beside it.
pub fn simulate(options: SimOptions, bag: &Path) -> Result<SimReport, SimError> {
    let config = config_path(bag);
    if config == bag {
        return Err(SimError::InvalidOption {
            name: "out",
            reason: format!(
                "{} would be overwritten by its own parameter file; name the bag .mcap",
                bag.display()
            ),
        });
    }
    let session = Session::new(options)?;
    session.write_bag(bag)?;
    let o = session.options();
    // The default patient's header stays as it always was.
    let patient = if o.patient == Patient::default() {
        String::new()
    } else {
        format!("# Patient: {}.\n", o.patient.describe())
    };
    let text = format!(
        "# Written by `leg_dh simulate --seed {} --duration {} --rate {}` with {}.\n\
         # CT calibration of the simulated session; true lengths L4 = {} m, L10 = {} m.\n{patient}{}",
        o.seed,
        o.duration,
        o.rate,
        bag.file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default(),
        o.femur_length,
        o.tibia_length,
        session.config().to_params_yaml()
    );
    std::fs::write(&config, text).map_err(|source| SimError::Io {
        path: config.display().to_string(),
        source,
    })?;
    Ok(SimReport {
        samples: session.len(),
        bag: bag.to_owned(),
        config,
    })
}
