//! The command path's rules, without ROS: a desired joint vector (from `LegJointAngles`
//! or merged from a `JointState`) is checked field by field (finite, known joint, range,
//! locked joint, procedure), becomes a foot pose in the one published frame, and is then
//! checked against the motion limits from the last target actually published. A
//! rejection says which field and which limit; nothing is ever clamped.
//!
//! Checking is separate from committing: [`CommandGate::check`] changes nothing, and
//! [`CommandGate::commit`] records a target only once it went out, so the limits always
//! start from what a subscriber can have seen.

use std::collections::BTreeMap;
use std::time::Instant;

use nalgebra::IsometryMatrix3;

use crate::model::limits::validate;

pub use super::motion_window::angle_between;
use crate::model::{Anatomical, Joint, JointError, JointLimits, KneeCoupling, Leg, Procedure};
use crate::params::{procedure_named, LegConfig, MotionLimits};

use super::command_clock::StampError;
use super::motion_window::{Breach, MotionWindow};

/// Why a command produced no foot target. `field()` names what was wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Rejection {
    /// A joint value is not finite, outside its limit or locked by the procedure.
    #[error(transparent)]
    Joint(#[from] JointError),
    /// The command names no configured procedure.
    #[error("procedure: {0}")]
    Procedure(String),
    /// A `JointState` name that is no canonical joint name.
    #[error("name: unknown joint '{0}' (canonical names: {names})", names = crate::model::JOINT_NAMES.join(", "))]
    UnknownJoint(String),
    /// A `JointState` names a joint twice.
    #[error("name: joint '{0}' is named twice")]
    DuplicateJoint(String),
    /// A `JointState` names no joint.
    #[error("name: a JointState command must name at least one joint")]
    NoJoint,
    /// A `JointState` whose `name` and `position` differ in length.
    #[error("position: {positions} positions for {names} names (must be equal)")]
    Lengths {
        /// Length of `name`.
        names: usize,
        /// Length of `position`.
        positions: usize,
    },
    /// The target is farther than `max_foot_step` from where the limits start.
    #[error("max_foot_step: the foot would move {distance:.6} m from {from}, more than max_foot_step {limit} m")]
    Step {
        /// Distance of the target from the start (m).
        distance: f64,
        /// `max_foot_step` (m).
        limit: f64,
        /// The start, in words: the last published target, the measured foot or the
        /// straight leg.
        from: &'static str,
    },
    /// The target turns more than `max_foot_rotation_step` from where the limits start.
    #[error("max_foot_rotation_step: the foot would turn {angle:.6} rad from {from}, more than max_foot_rotation_step {limit} rad")]
    Rotation {
        /// Angle of the target from the start (rad).
        angle: f64,
        /// `max_foot_rotation_step` (rad).
        limit: f64,
        /// The start, in words, as for [`Rejection::Step`].
        from: &'static str,
    },
    /// The target moves faster than `max_foot_speed` allows from an earlier held target.
    #[error("max_foot_speed: the foot would move {distance:.6} m from the target held until {seconds:.6} s before (arrival time), more than max_foot_step + max_foot_speed · {seconds:.6} s = {allowed:.6} m")]
    Speed {
        /// Distance of the target from that earlier target (m).
        distance: f64,
        /// Time since that target stopped being the held one (s, arrival time).
        seconds: f64,
        /// `max_foot_step + max_foot_speed · seconds` (m).
        allowed: f64,
    },
    /// The target turns faster than `max_foot_angular_speed` allows from an earlier held
    /// target.
    #[error("max_foot_angular_speed: the foot would turn {angle:.6} rad from the target held until {seconds:.6} s before (arrival time), more than max_foot_rotation_step + max_foot_angular_speed · {seconds:.6} s = {allowed:.6} rad")]
    AngularSpeed {
        /// Angle of the target from that earlier target (rad).
        angle: f64,
        /// Time since that target stopped being the held one (s, arrival time).
        seconds: f64,
        /// `max_foot_rotation_step + max_foot_angular_speed · seconds` (rad).
        allowed: f64,
    },
    /// The motion window's history is full of targets that still bind.
    #[error("motion_window: {} earlier targets still bind the next one (a stream at the speed limit itself); the oldest leaves the window first", super::motion_window::HISTORY)]
    WindowFull,
    /// The command's header stamp is refused.
    #[error(transparent)]
    Stamp(#[from] StampError),
    /// Targets go in the tracker's frame, and no fresh pelvis pose places them there.
    #[error("foot_target_frame: no foot target in '{frame}': pelvis tracking is stale (no valid pelvis pose within tracking_timeout)")]
    PelvisStale {
        /// The configured `foot_target_frame`.
        frame: String,
    },
    /// Targets go in a tracker frame the pelvis poses do not arrive in.
    #[error("foot_target_frame: no foot target in '{want}': the pelvis poses arrive in '{got}'")]
    PelvisFrame {
        /// The configured `foot_target_frame`.
        want: String,
        /// The `frame_id` the pelvis poses arrive in.
        got: String,
    },
}

impl Rejection {
    /// The message field (or parameter) the rejection is about.
    pub fn field(&self) -> &'static str {
        match self {
            Rejection::Joint(e) => e.joint().name(),
            Rejection::Procedure(_) => "procedure",
            Rejection::UnknownJoint(_) | Rejection::DuplicateJoint(_) | Rejection::NoJoint => {
                "name"
            }
            Rejection::Lengths { .. } => "position",
            Rejection::Step { .. } => "max_foot_step",
            Rejection::Rotation { .. } => "max_foot_rotation_step",
            Rejection::Speed { .. } => "max_foot_speed",
            Rejection::AngularSpeed { .. } => "max_foot_angular_speed",
            Rejection::WindowFull => "motion_window",
            Rejection::Stamp(StampError::Stale { .. }) => "command_max_delay",
            Rejection::Stamp(_) => "header.stamp",
            Rejection::PelvisStale { .. } | Rejection::PelvisFrame { .. } => "foot_target_frame",
        }
    }
}

/// What a command is checked against: part of the node's model, built once per accepted
/// parameter set.
#[derive(Debug, Clone)]
pub struct CommandModel {
    /// The patient's leg.
    pub leg: Leg,
    /// The knee translations as curves of flexion.
    pub coupling: KneeCoupling,
    /// The joint limits (rad, m), the same ones the measurement flags against.
    pub joint_limits: JointLimits,
    /// The configured procedures by name.
    pub procedures: BTreeMap<String, Procedure>,
    /// The procedure of a command that names none.
    pub default_procedure: String,
    /// The limits between published foot targets.
    pub limits: MotionLimits,
    /// Replace the commanded knee translations by the coupling curves of flexion.
    pub apply_coupling: bool,
}

impl CommandModel {
    /// The command model of `patient`'s built `leg` and `coupling`.
    pub fn new(
        patient: &LegConfig,
        leg: Leg,
        coupling: KneeCoupling,
        limits: MotionLimits,
        apply_coupling: bool,
    ) -> Self {
        Self {
            leg,
            coupling,
            joint_limits: patient.limits,
            procedures: patient.procedures.clone(),
            default_procedure: patient.procedure.clone(),
            limits,
            apply_coupling,
        }
    }
}

/// An accepted command: the joint vector the model was run on, the vector as commanded
/// (what JointState merges start from), and the target in the published frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Accepted {
    /// The joint vector the model ran on (after the coupling, when it applies).
    pub angles: Anatomical,
    /// The joint vector as commanded.
    pub commanded: Anatomical,
    /// The foot target in the published frame (m, rad).
    pub target: IsometryMatrix3<f64>,
}

/// Where a command's target goes, and what the limits start from when no target has
/// been published yet.
#[derive(Debug, Clone, Copy)]
pub struct Placement {
    /// The published frame from W.
    pub frame_from_w: IsometryMatrix3<f64>,
    /// The measured foot pose in the published frame, if tracking is fresh.
    pub measured_foot: Option<IsometryMatrix3<f64>>,
}

/// The published targets the limits start from, and the last command as commanded.
#[derive(Debug, Clone)]
pub struct CommandGate {
    last: Anatomical,
    window: MotionWindow,
}

impl Default for CommandGate {
    fn default() -> Self {
        Self {
            last: Anatomical::STRAIGHT,
            window: MotionWindow::new(),
        }
    }
}

impl CommandGate {
    /// A gate with no target published and the straight leg as the last command.
    pub fn new() -> Self {
        Self::default()
    }

    /// Whether a target has been published: then the limits start from it, and the
    /// measured foot is not needed.
    pub fn published(&self) -> bool {
        self.window.held().is_some()
    }

    /// How many earlier published targets still bind the next one.
    pub fn window_len(&self) -> usize {
        self.window.len()
    }

    /// The values a JointState names replace the last published ones; the rest stay.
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
        if names.is_empty() {
            return Err(Rejection::NoJoint);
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

    /// Checks `anat` for `procedure` ("" = the configured one), places its foot, and
    /// checks the motion limits over every window of published targets (see
    /// [`MotionWindow`]); the first target is judged against the measured foot pose when
    /// tracking is fresh, else against the straight leg. Changes nothing.
    pub fn check(
        &self,
        model: &CommandModel,
        anat: Anatomical,
        procedure: &str,
        place: &Placement,
        now: Instant,
    ) -> Result<Accepted, Rejection> {
        let proc = procedure_named(&model.procedures, &model.default_procedure, procedure)
            .map_err(Rejection::Procedure)?;
        validate(&anat, &model.joint_limits, proc)?;
        let run = if model.apply_coupling {
            let run = model.coupling.apply(&anat);
            validate(&run, &model.joint_limits, proc)?;
            run
        } else {
            anat
        };
        let target = place.frame_from_w * model.leg.foot_pose(&model.leg.to_dh(&run));
        let l = &model.limits;
        if self.window.held().is_some() {
            let from = "the last published target";
            self.window
                .check(&target, now, l, l.window())
                .map_err(|b| Rejection::from_breach(b, l, from))?;
        } else if let Some(m) = place.measured_foot {
            first_step(&target, "the measured foot", m, l)?;
        } else {
            let straight = place.frame_from_w * model.leg.foot_pose(&model.leg.table().straight());
            first_step(&target, "the straight leg", straight, l)?;
        }
        Ok(Accepted {
            angles: run,
            commanded: anat,
            target,
        })
    }

    /// `accepted` was published (its command arrived at `at`): the limits and
    /// JointState merges go on from it.
    pub fn commit(&mut self, model: &CommandModel, accepted: &Accepted, at: Instant) {
        self.last = accepted.commanded;
        let l = &model.limits;
        self.window.commit(accepted.target, at, l, l.window());
    }
}

/// The step and rotation limits between the first target and `base`, where the foot is
/// (`from` names it) before any target was published.
fn first_step(
    target: &IsometryMatrix3<f64>,
    from: &'static str,
    base: IsometryMatrix3<f64>,
    l: &MotionLimits,
) -> Result<(), Rejection> {
    let distance = (target.translation.vector - base.translation.vector).norm();
    let angle = angle_between(&base.rotation, &target.rotation);
    if distance.is_nan() || distance > l.max_foot_step {
        Err(Rejection::Step {
            distance,
            limit: l.max_foot_step,
            from,
        })
    } else if angle.is_nan() || angle > l.max_foot_rotation_step {
        Err(Rejection::Rotation {
            angle,
            limit: l.max_foot_rotation_step,
            from,
        })
    } else {
        Ok(())
    }
}

impl Rejection {
    /// A breach of the window rule, against the held target `from` names.
    fn from_breach(b: Breach, l: &MotionLimits, from: &'static str) -> Self {
        match b {
            Breach::Step { distance } => Rejection::Step {
                distance,
                limit: l.max_foot_step,
                from,
            },
            Breach::Rotation { angle } => Rejection::Rotation {
                angle,
                limit: l.max_foot_rotation_step,
                from,
            },
            Breach::Speed {
                distance,
                seconds,
                allowed,
            } => Rejection::Speed {
                distance,
                seconds,
                allowed,
            },
            Breach::AngularSpeed {
                angle,
                seconds,
                allowed,
            } => Rejection::AngularSpeed {
                angle,
                seconds,
                allowed,
            },
            Breach::Full => Rejection::WindowFull,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::pelvis_from_w;
    use nalgebra::Rotation3;
    use std::time::Duration;

    /// L10: the foot is this far below the knee.
    const L10: f64 = 0.372;

    fn limits(step: f64) -> MotionLimits {
        MotionLimits {
            max_foot_step: step,
            max_foot_rotation_step: 0.1,
            max_foot_speed: 0.5,
            max_foot_angular_speed: 2.0,
            motion_window: 1.0,
        }
    }

    fn model(step: f64) -> CommandModel {
        let config = LegConfig::builtin();
        CommandModel::new(
            &config,
            config.leg().unwrap(),
            config.knee_coupling().unwrap(),
            limits(step),
            false,
        )
    }

    fn root() -> Placement {
        Placement {
            frame_from_w: pelvis_from_w(),
            measured_foot: None,
        }
    }

    fn with(j: Joint, v: f64) -> Anatomical {
        let mut a = Anatomical::STRAIGHT;
        a.set(j, v);
        a
    }

    /// Knee flexion swings the foot on a chord 2 L10 sin(θ/2).
    fn chord(theta: f64) -> f64 {
        2.0 * L10 * (theta / 2.0).sin()
    }

    #[test]
    fn a_valid_command_gives_the_models_foot_in_the_published_frame() {
        let m = model(10.0);
        let g = CommandGate::new();
        let a = with(Joint::KneeFlexion, 0.05);
        let acc = g.check(&m, a, "", &root(), Instant::now()).unwrap();
        assert_eq!(
            acc.target,
            pelvis_from_w() * m.leg.foot_pose(&m.leg.to_dh(&a))
        );
        // Posterior is -x in the URDF root: the foot swings back by L10 sin(θ).
        assert!((acc.target.translation.x + L10 * 0.05f64.sin()).abs() < 1e-12);
    }

    #[test]
    fn field_checks_come_first_and_name_the_field() {
        let m = model(0.001);
        let g = CommandGate::new();
        let now = Instant::now();
        let check = |a, p: &str| g.check(&m, a, p, &root(), now).unwrap_err();
        assert_eq!(
            check(with(Joint::KneeVarus, f64::NAN), "").field(),
            "knee_varus"
        );
        let e = check(with(Joint::HipFlexion, 3.0), "");
        assert_eq!(e.field(), "hip_flexion");
        assert!(e.to_string().contains("outside its limit"), "{e}");
        let e = check(Anatomical::STRAIGHT, "nope");
        assert_eq!(e.field(), "procedure");
        assert!(e.to_string().contains("unknown procedure 'nope'"), "{e}");
        assert_eq!(
            check(with(Joint::KneeGap, 0.001), "knee_arthroscopy").field(),
            "knee_gap"
        );
        let e = check(with(Joint::KneeFlexion, 0.5), "");
        assert_eq!(e.field(), "max_foot_step");
        assert!(e.to_string().contains("the straight leg"), "{e}");
    }

    #[test]
    fn a_rotation_with_no_displacement_is_refused_by_the_rotation_step() {
        // At the straight leg the foot lies on the femur's long axis, the axis of hip
        // rotation: 0.3 rad turns the foot 0.3 rad and moves it 0 m.
        let m = model(0.02);
        let g = CommandGate::new();
        let e = g
            .check(
                &m,
                with(Joint::HipRotation, 0.3),
                "",
                &root(),
                Instant::now(),
            )
            .unwrap_err();
        match e {
            Rejection::Rotation { angle, limit, .. } => {
                assert!((angle - 0.3).abs() < 1e-12, "{angle}");
                assert_eq!(limit, 0.1);
            }
            e => panic!("{e}"),
        }
        assert!(g
            .check(
                &m,
                with(Joint::HipRotation, 0.09),
                "",
                &root(),
                Instant::now()
            )
            .is_ok());
    }

    #[test]
    fn the_limits_start_from_the_last_published_target() {
        let m = model(0.02);
        let mut g = CommandGate::new();
        let t0 = Instant::now();
        let a = g
            .check(&m, with(Joint::KneeFlexion, 0.04), "", &root(), t0)
            .unwrap();
        // Checked, not published: the next check still starts from the straight leg.
        let e = g
            .check(&m, with(Joint::KneeFlexion, 0.08), "", &root(), t0)
            .unwrap_err();
        assert!(e.to_string().contains("straight leg"), "{e}");
        g.commit(&m, &a, t0);
        let later = t0 + Duration::from_secs(1);
        let b = g
            .check(&m, with(Joint::KneeFlexion, 0.08), "", &root(), later)
            .unwrap();
        let e = g
            .check(&m, with(Joint::KneeFlexion, 0.12), "", &root(), later)
            .unwrap_err();
        assert!(e.to_string().contains("last published target"), "{e}");
        match e {
            Rejection::Step { distance, .. } => {
                assert!((distance - chord(0.08)).abs() < 1e-12, "{distance}")
            }
            e => panic!("{e}"),
        }
        g.commit(&m, &b, later);
        assert!(g
            .check(
                &m,
                with(Joint::KneeFlexion, 0.12),
                "",
                &root(),
                later + Duration::from_secs(1)
            )
            .is_ok());
    }

    #[test]
    fn speed_is_judged_from_the_end_of_each_hold() {
        let m = model(0.02);
        let mut g = CommandGate::new();
        let t0 = Instant::now();
        let commit = |g: &mut CommandGate, k: f64, at: Instant| {
            let a = g
                .check(&m, with(Joint::KneeFlexion, k), "", &root(), at)
                .unwrap();
            g.commit(&m, &a, at);
        };
        commit(&mut g, 0.0, t0);
        // 0.04 rad: a 14.88 mm chord, under the step; the straight leg is held until t1.
        let t1 = t0 + Duration::from_secs(1);
        commit(&mut g, 0.04, t1);
        // 10 ms after t1, 0.08 rad is 14.87 mm from the held target but 29.75 mm from the
        // straight leg, which may be at most 20 mm + 0.5 m/s · 10 ms = 25 mm away.
        let at = t1 + Duration::from_millis(10);
        match g.check(&m, with(Joint::KneeFlexion, 0.08), "", &root(), at) {
            Err(Rejection::Speed {
                distance,
                seconds,
                allowed,
            }) => {
                assert!((distance - chord(0.08)).abs() < 1e-12, "{distance}");
                assert!((seconds - 0.010).abs() < 1e-9, "{seconds}");
                assert!((allowed - 0.025).abs() < 1e-9, "{allowed}");
            }
            r => panic!("{r:?}"),
        }
        // 20 ms after t1 the straight leg allows 30 mm.
        let at = t1 + Duration::from_millis(20);
        assert!(g
            .check(&m, with(Joint::KneeFlexion, 0.08), "", &root(), at)
            .is_ok());
    }

    #[test]
    fn angular_speed_is_judged_from_the_end_of_each_hold() {
        // At the straight leg hip rotation turns the foot about its own axis: 0.08 rad
        // turns it 0.08 rad and moves it 0 m.
        let m = model(0.02);
        let mut g = CommandGate::new();
        let t0 = Instant::now();
        for (r, at) in [(0.0, t0), (0.08, t0 + Duration::from_secs(1))] {
            let a = g
                .check(&m, with(Joint::HipRotation, r), "", &root(), at)
                .unwrap();
            g.commit(&m, &a, at);
        }
        // 0.16 rad is 0.08 rad from the held target, 0.16 from the straight leg held
        // until 10 ms ago: at most 0.1 + 2 rad/s · 0.01 s = 0.12 rad.
        let at = t0 + Duration::from_millis(1010);
        match g.check(&m, with(Joint::HipRotation, 0.16), "", &root(), at) {
            Err(Rejection::AngularSpeed { angle, allowed, .. }) => {
                assert!((angle - 0.16).abs() < 1e-12, "{angle}");
                assert!((allowed - 0.12).abs() < 1e-9, "{allowed}");
            }
            r => panic!("{r:?}"),
        }
        let at = t0 + Duration::from_millis(1031);
        assert!(g
            .check(&m, with(Joint::HipRotation, 0.16), "", &root(), at)
            .is_ok());
    }

    #[test]
    fn a_burst_after_a_pause_moves_one_step_in_all() {
        // 40 commands 0.1 ms apart after 2 s of holding the straight leg, each 0.027 rad
        // (10.04 mm) further: the pause earns no credit, so only the first goes out.
        let m = model(0.02);
        let mut g = CommandGate::new();
        let t0 = Instant::now();
        let a = g.check(&m, Anatomical::STRAIGHT, "", &root(), t0).unwrap();
        g.commit(&m, &a, t0);
        let start = t0 + Duration::from_secs(2);
        let mut sent = Vec::new();
        for k in 1..=40u32 {
            let at = start + Duration::from_micros(100 * u64::from(k));
            let knee = 0.027 * f64::from(k);
            if let Ok(a) = g.check(&m, with(Joint::KneeFlexion, knee), "", &root(), at) {
                g.commit(&m, &a, at);
                sent.push(knee);
            }
        }
        assert_eq!(sent, vec![0.027]);
        // The window only ever widens by the speed: 40 ms after the last burst command,
        // 20 mm + 0.5 m/s · 40 ms = 40 mm from the straight leg is allowed.
        let at = start + Duration::from_millis(4 + 40);
        let far = 2.0 * (0.038f64 / (2.0 * L10)).asin();
        assert!((chord(far) - 0.038).abs() < 1e-12);
        assert!(
            g.check(&m, with(Joint::KneeFlexion, far), "", &root(), at)
                .is_err(),
            "more than a step from the held target"
        );
        let a = g
            .check(&m, with(Joint::KneeFlexion, 0.027 + 0.05), "", &root(), at)
            .unwrap();
        g.commit(&m, &a, at);
    }

    #[test]
    fn a_held_pose_is_never_refused() {
        // Re-sending the last target: zero motion, however fast, for any pose.
        let m = model(0.02);
        let mut g = CommandGate::new();
        let t0 = Instant::now();
        for k in 0..200 {
            let mut a = with(Joint::KneeFlexion, 0.001 * k as f64);
            a.set(Joint::HipRotation, 0.0005 * k as f64);
            let at = t0 + Duration::from_millis(40 * k);
            let acc = g.check(&m, a, "", &root(), at).unwrap();
            g.commit(&m, &acc, at);
            for j in 1..3 {
                let again = at + Duration::from_micros(j);
                let r = g.check(&m, a, "", &root(), again);
                assert!(r.is_ok(), "pose {k}, repeat {j}: {r:?}");
            }
        }
        let r = Rotation3::from_euler_angles(0.3, -0.2, 0.1);
        assert_eq!(angle_between(&r, &r), 0.0);
        assert!(
            (angle_between(&r, &(r * Rotation3::from_euler_angles(1e-9, 0.0, 0.0))) - 1e-9).abs()
                < 1e-15
        );
    }

    #[test]
    fn a_clumped_stream_is_judged_over_the_window() {
        // Clumps of 100 targets 1 µs apart, each 1 µm further, every 20 ms: within a
        // clump 1 m/s, over the window 100 µm / 20 ms = 5 mm/s. Judged from a window
        // back, every target goes out; judged from the previous target, none after the
        // first of each clump would.
        let m = model(0.02);
        let mut g = CommandGate::new();
        let start = Instant::now();
        let a = g
            .check(&m, Anatomical::STRAIGHT, "", &root(), start)
            .unwrap();
        g.commit(&m, &a, start);
        let t0 = start + Duration::from_secs(1);
        let mut sent = 0;
        let mut k = 1u32;
        for clump in 0..10u64 {
            for j in 0..100u64 {
                let at = t0 + Duration::from_millis(20 * clump) + Duration::from_micros(j);
                let knee = f64::from(k) * 1e-6 / L10;
                k += 1;
                let r = g.check(&m, with(Joint::KneeFlexion, knee), "", &root(), at);
                if let Ok(acc) = r {
                    g.commit(&m, &acc, at);
                    sent += 1;
                }
            }
        }
        assert_eq!(sent, 1000);
        // Each clump's targets are dominated by the next clump's first.
        assert!(g.window.len() <= 101, "{}", g.window.len());
    }

    #[test]
    fn the_measured_foot_pose_is_the_first_reference() {
        let m = model(0.020);
        let g = CommandGate::new();
        let measured_at = |a: &Anatomical| pelvis_from_w() * m.leg.foot_pose(&m.leg.to_dh(a));
        let place = Placement {
            frame_from_w: pelvis_from_w(),
            measured_foot: Some(measured_at(&with(Joint::KneeFlexion, 0.3))),
        };
        let now = Instant::now();
        assert!(g
            .check(&m, with(Joint::KneeFlexion, 0.04), "", &place, now)
            .is_err());
        let e = g.check(&m, with(Joint::KneeFlexion, 0.3 + 0.04), "", &place, now);
        assert!(e.is_ok(), "{e:?}");
        // A turn of the foot about its own axis with tracking fresh: 0.69 + 0.52 rad of
        // hip and knee rotation at the straight leg move the foot 0 m and turn it 1.21 rad.
        let place = Placement {
            frame_from_w: pelvis_from_w(),
            measured_foot: Some(measured_at(&Anatomical::STRAIGHT)),
        };
        let mut turn = with(Joint::HipRotation, 0.69);
        turn.set(Joint::KneeRotation, 0.52);
        let mut m = m;
        for l in &mut m.joint_limits.0 {
            (l.lower, l.upper) = (-3.0, 3.0);
        }
        match g.check(&m, turn, "", &place, now) {
            Err(Rejection::Rotation { angle, from, .. }) => {
                assert!((angle - 1.21).abs() < 1e-9, "{angle}");
                assert_eq!(from, "the measured foot");
            }
            r => panic!("{r:?}"),
        }
    }

    #[test]
    fn joint_states_merge_onto_the_last_published_values() {
        let m = model(10.0);
        let mut g = CommandGate::new();
        let t0 = Instant::now();
        let a = g
            .check(&m, with(Joint::HipFlexion, 0.05), "", &root(), t0)
            .unwrap();
        assert_eq!(
            g.merge_joint_state(&["knee_flexion".into()], &[0.4])
                .unwrap()
                .get(Joint::HipFlexion),
            0.0
        );
        g.commit(&m, &a, t0);
        let a = g
            .merge_joint_state(&["knee_flexion".into()], &[0.4])
            .unwrap();
        assert_eq!(a.get(Joint::HipFlexion), 0.05);
        assert_eq!(a.get(Joint::KneeFlexion), 0.4);
        let e = g.merge_joint_state(&["knee".into()], &[0.4]).unwrap_err();
        assert_eq!(e.field(), "name");
        assert_eq!(
            g.merge_joint_state(&[], &[]).unwrap_err(),
            Rejection::NoJoint
        );
        let e = g
            .merge_joint_state(&["knee_flexion".into()], &[])
            .unwrap_err();
        assert_eq!(e.field(), "position");
        let e = g
            .merge_joint_state(&["knee_flexion".into(), "knee_flexion".into()], &[0.1, 0.2])
            .unwrap_err();
        assert_eq!(e.field(), "name");
        let a = g
            .merge_joint_state(&["knee_gap".into()], &[f64::NAN])
            .unwrap();
        assert_eq!(
            g.check(&m, a, "", &root(), t0).unwrap_err().field(),
            "knee_gap"
        );
    }

    #[test]
    fn coupling_replaces_the_commanded_sliding_when_asked() {
        let mut m = model(10.0);
        m.apply_coupling = true;
        m.limits.max_foot_rotation_step = 0.5;
        let g = CommandGate::new();
        let acc = g
            .check(
                &m,
                with(Joint::KneeFlexion, 86.6f64.to_radians()),
                "",
                &root(),
                Instant::now(),
            )
            .unwrap_err();
        // The rotation step refuses 1.5 rad from the straight leg; the sliding is applied
        // before any limit, so the refused target already carries it.
        assert_eq!(acc.field(), "max_foot_rotation_step");
        m.limits = MotionLimits {
            max_foot_step: 0.1,
            max_foot_rotation_step: 0.5,
            max_foot_speed: 2.0,
            max_foot_angular_speed: 10.0,
            motion_window: 1.0,
        };
        let mut g = CommandGate::new();
        let mut t = Instant::now();
        let mut k = 0.0;
        let mut acc = None;
        while k < 86.6f64.to_radians() {
            k = (k + 0.2f64).min(86.6f64.to_radians());
            t += Duration::from_secs(1);
            let a = g
                .check(&m, with(Joint::KneeFlexion, k), "", &root(), t)
                .unwrap();
            g.commit(&m, &a, t);
            acc = Some(a);
        }
        assert!((acc.unwrap().angles.get(Joint::KneeSliding) - 0.0145).abs() < 1e-12);
    }

    #[test]
    fn coupling_applies_all_three_curves_to_a_command() {
        let mut config = LegConfig::builtin();
        let k = &mut config.coupling;
        k.flexion_knots = vec![0.0, 0.5, 1.0];
        k.sliding_knots = vec![0.002, 0.004, 0.006];
        k.medial_knots = vec![0.001, -0.002, 0.003];
        k.gap_knots = vec![-0.001, 0.0015, 0.002];
        let wide = MotionLimits {
            max_foot_step: 0.5,
            max_foot_rotation_step: 1.0,
            max_foot_speed: 100.0,
            max_foot_angular_speed: 100.0,
            motion_window: 1.0,
        };
        let model = |apply_coupling| {
            CommandModel::new(
                &config,
                config.leg().unwrap(),
                config.knee_coupling().unwrap(),
                wide,
                apply_coupling,
            )
        };
        let check = |m: &CommandModel| {
            CommandGate::new()
                .check(
                    m,
                    with(Joint::KneeFlexion, 0.5),
                    "",
                    &root(),
                    Instant::now(),
                )
                .unwrap()
        };
        let (on, off) = (check(&model(true)), check(&model(false)));
        // A shape-preserving cubic passes through its knots.
        let (s, m, g) = (0.004, -0.002, 0.0015);
        assert_eq!(on.angles.get(Joint::KneeSliding), s);
        assert_eq!(on.angles.get(Joint::KneeMedial), m);
        assert_eq!(on.angles.get(Joint::KneeGap), g);
        assert_eq!(off.angles.get(Joint::KneeMedial), 0.0);
        // The three prismatic axes are orthonormal and turn nothing: the foot moves by
        // |(s, m, g)| and keeps its orientation.
        let moved = (on.target.translation.vector - off.target.translation.vector).norm();
        assert!(
            (moved - (s * s + m * m + g * g).sqrt()).abs() < 1e-15,
            "{moved}"
        );
        assert!((on.target.rotation.matrix() - off.target.rotation.matrix()).norm() < 1e-15);
    }
}
