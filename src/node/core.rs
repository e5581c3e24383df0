//! The node's behaviour as plain Rust: messages in, messages out, no DDS. `ros.rs` only
//! moves messages between DDS and these methods, so everything a surgical robot relies
//! on (what is refused, which frame a target is in, when tracking is stale) is tested
//! here without a network.

use std::time::Instant;

use nalgebra::{IsometryMatrix3, UnitQuaternion};

use super::commands::{foot_target, Accepted, CommandGate, CommandModel, Rejection};
use super::diagnostics::{self, CommandStats, TrackingOutputs};
use super::messages::{
    DiagnosticArray, Header, JointState, LegJointAngles, ModelError, Point, Pose, PoseStamped,
    Quaternion, Time,
};
use super::params::Settings;
use super::tracking::{Arrival, Sample, TrackingState};
use crate::measure::{Body, Measurer};
use crate::model::{SlidingCurve, JOINT_NAMES};

/// The URDF root, the frame of foot targets while no fresh pelvis pose is known.
pub const URDF_ROOT: &str = "pelvis";

#[derive(Debug, thiserror::Error)]
pub enum CoreError {
    #[error("model: {0}")]
    Model(String),
}

pub struct Core {
    settings: Settings,
    model: CommandModel,
    measurer: Measurer,
    gate: CommandGate,
    tracking: TrackingState,
    pub commands: CommandStats,
    pub outputs: TrackingOutputs,
    /// The gate as it was before the last accepted command, until its target is sent.
    undo: Option<CommandGate>,
    samples: Vec<Sample>,
}

fn command_model(s: &Settings) -> Result<(CommandModel, Measurer), CoreError> {
    let c = &s.config;
    let model = CommandModel {
        leg: c.leg().map_err(|e| CoreError::Model(e.to_string()))?,
        curve: SlidingCurve::new(&c.coupling.flexion_knots, &c.coupling.sliding_knots)
            .map_err(|e| CoreError::Model(e.to_string()))?,
        config: c.clone(),
        max_foot_step: s.node.max_foot_step,
        apply_coupling: s.node.apply_coupling_to_commands,
    };
    let measurer = Measurer::new(c).map_err(|e| CoreError::Model(e.to_string()))?;
    Ok((model, measurer))
}

fn pose_msg(header: Header, t: &IsometryMatrix3<f64>) -> PoseStamped {
    let q = UnitQuaternion::from_rotation_matrix(&t.rotation);
    let p = t.translation.vector;
    PoseStamped {
        header,
        pose: Pose {
            position: Point {
                x: p.x,
                y: p.y,
                z: p.z,
            },
            orientation: Quaternion {
                x: q.i,
                y: q.j,
                z: q.k,
                w: q.w,
            },
        },
    }
}

impl Core {
    pub fn new(settings: Settings) -> Result<Self, CoreError> {
        let (model, measurer) = command_model(&settings)?;
        Ok(Self {
            tracking: TrackingState::new(
                settings.config.tracking.pairing_tolerance,
                settings.node.tracking_timeout,
            ),
            settings,
            model,
            measurer,
            gate: CommandGate::new(),
            commands: CommandStats::default(),
            outputs: TrackingOutputs::default(),
            undo: None,
            samples: Vec::new(),
        })
    }

    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// A validated parameter change: applies from the next message on.
    pub fn reconfigure(&mut self, settings: Settings) -> Result<(), CoreError> {
        let (model, measurer) = command_model(&settings)?;
        self.tracking.reconfigure(
            settings.config.tracking.pairing_tolerance,
            settings.node.tracking_timeout,
        );
        self.gate.model_changed(&model);
        self.model = model;
        self.measurer = measurer;
        self.settings = settings;
        Ok(())
    }

    pub fn urdf(&self) -> Result<String, CoreError> {
        crate::urdf::to_string(&self.settings.config).map_err(|e| CoreError::Model(e.to_string()))
    }

    fn finish(
        &mut self,
        before: CommandGate,
        result: Result<Accepted, Rejection>,
        stamp: Time,
        now: Instant,
    ) -> Result<PoseStamped, Rejection> {
        match result {
            Ok(acc) => {
                self.commands.accept();
                self.undo = Some(before);
                let pelvis = self.tracking.fresh_pelvis(now);
                let frame = pelvis.map_or(URDF_ROOT, |(_, f)| f).to_owned();
                let target = foot_target(
                    &acc.foot_w,
                    pelvis.map(|(p, _)| p),
                    &self.settings.config.calibration,
                );
                let stamp = if stamp.is_zero() { Time::now() } else { stamp };
                Ok(pose_msg(
                    Header {
                        stamp,
                        frame_id: frame,
                    },
                    &target,
                ))
            }
            Err(e) => {
                self.commands.reject(&e.field(), &e.to_string());
                Err(e)
            }
        }
    }

    /// A `LegJointAngles` command: the foot target, or why there is none.
    pub fn on_angles(
        &mut self,
        msg: &LegJointAngles,
        now: Instant,
    ) -> Result<PoseStamped, Rejection> {
        let measured = self.tracking.fresh_measured_foot_w(now);
        let before = self.gate.clone();
        let r = self
            .gate
            .accept(&self.model, msg.anatomical(), &msg.procedure, measured);
        self.finish(before, r, msg.header.stamp, now)
    }

    /// A `JointState` command by canonical joint names (the configured procedure).
    pub fn on_joint_state(
        &mut self,
        msg: &JointState,
        now: Instant,
    ) -> Result<PoseStamped, Rejection> {
        let measured = self.tracking.fresh_measured_foot_w(now);
        let before = self.gate.clone();
        let r = self
            .gate
            .merge_joint_state(&msg.name, &msg.position)
            .and_then(|a| self.gate.accept(&self.model, a, "", measured));
        self.finish(before, r, msg.header.stamp, now)
    }

    /// Whether the last accepted command's target went out (counted in
    /// `commands.targets`). If it did not, the command is undone, so the step limit and
    /// JointState merges go on from the last target a subscriber can have seen: otherwise
    /// two accepted steps, the first never sent, would reach the robot as one jump of
    /// twice `max_foot_step`.
    pub fn target_sent(&mut self, sent: bool) {
        match self.undo.take() {
            Some(gate) if !sent => self.gate = gate,
            _ => {}
        }
    }

    /// A tracked pose: the `ModelError` and measured `JointState` of every sample it
    /// completes.
    pub fn on_pose(
        &mut self,
        body: Body,
        msg: &PoseStamped,
        now: Instant,
    ) -> Vec<(ModelError, JointState)> {
        let p = &msg.pose;
        let arrival = Arrival {
            position: [p.position.x, p.position.y, p.position.z],
            orientation: [
                p.orientation.x,
                p.orientation.y,
                p.orientation.z,
                p.orientation.w,
            ],
            frame_id: msg.header.frame_id.clone(),
            at: now,
        };
        self.samples.clear();
        self.tracking.push(
            body,
            msg.header.stamp.to_nanos(),
            arrival,
            &self.measurer,
            &mut self.samples,
        );
        self.samples
            .iter()
            .map(|s| {
                let header = Header {
                    stamp: Time::from_nanos(s.stamp_ns),
                    frame_id: s.frame_id.clone(),
                };
                let joints = JointState {
                    header: header.clone(),
                    name: JOINT_NAMES.iter().map(|n| (*n).to_owned()).collect(),
                    position: s.measurement.angles.0.to_vec(),
                    velocity: Vec::new(),
                    effort: Vec::new(),
                };
                (ModelError::from_measurement(header, &s.measurement), joints)
            })
            .collect()
    }

    /// Staleness check: `Some(stale)` when tracking went stale or fresh again.
    pub fn tick(&mut self, now: Instant) -> Option<bool> {
        self.tracking.tick(now)
    }

    /// When [`tick`](Self::tick) must run next without a new pose (`None`: no need).
    pub fn next_tick(&self, now: Instant) -> Option<Instant> {
        self.tracking.next_check(now)
    }

    pub fn diagnostics(&self, now: Instant) -> DiagnosticArray {
        let stale = self.tracking.stale_bodies(now);
        diagnostics::array(
            Time::now(),
            vec![
                diagnostics::commands_status(&self.commands, stale.iter().any(|s| *s)),
                diagnostics::tracking_status(
                    &self.tracking.counts,
                    stale,
                    self.tracking.last_invalid,
                    &self.outputs,
                ),
            ],
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Anatomical, Joint};
    use std::time::Duration;

    fn core(step: f64) -> Core {
        let mut s = super::super::params::load(&[], &[]).unwrap();
        s.node.max_foot_step = step;
        Core::new(s).unwrap()
    }

    fn angles(knee: f64) -> LegJointAngles {
        let mut a = Anatomical::STRAIGHT;
        a.set(Joint::KneeFlexion, knee);
        LegJointAngles::from_anatomical(
            Header {
                stamp: Time { sec: 5, nanosec: 6 },
                frame_id: String::new(),
            },
            &a,
            String::new(),
        )
    }

    fn pose(stamp: i64, frame: &str, xyz: [f64; 3], q: [f64; 4]) -> PoseStamped {
        PoseStamped {
            header: Header {
                stamp: Time::from_nanos(stamp),
                frame_id: frame.into(),
            },
            pose: Pose {
                position: Point {
                    x: xyz[0],
                    y: xyz[1],
                    z: xyz[2],
                },
                orientation: Quaternion {
                    x: q[0],
                    y: q[1],
                    z: q[2],
                    w: q[3],
                },
            },
        }
    }

    #[test]
    fn targets_are_in_the_urdf_root_without_tracking_and_keep_the_stamp() {
        let mut c = core(10.0);
        let t = c.on_angles(&angles(0.5), Instant::now()).unwrap();
        assert_eq!(t.header.frame_id, URDF_ROOT);
        assert_eq!(t.header.stamp, Time { sec: 5, nanosec: 6 });
        // Knee flexion swings the foot back: posterior is -x in the URDF root.
        assert!((t.pose.position.x + 0.372 * 0.5f64.sin()).abs() < 1e-12);
        let mut zero = angles(0.5);
        zero.header.stamp = Time::default();
        assert!(!c
            .on_angles(&zero, Instant::now())
            .unwrap()
            .header
            .stamp
            .is_zero());
    }

    #[test]
    fn targets_follow_a_fresh_pelvis_into_the_tracking_frame() {
        let mut c = core(10.0);
        let now = Instant::now();
        let id = [0.0, 0.0, 0.0, 1.0];
        c.on_pose(
            Body::Pelvis,
            &pose(1, "optitrack", [1.0, 0.0, 0.0], id),
            now,
        );
        c.on_pose(Body::Femur, &pose(1, "optitrack", [1.0, 0.0, 0.0], id), now);
        let out = c.on_pose(
            Body::Tibia,
            &pose(1, "optitrack", [1.0, 0.0, -0.453], id),
            now,
        );
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].0.header.frame_id, "optitrack");
        assert_eq!(out[0].1.name.len(), 10);
        assert_eq!(c.tick(now), Some(false));
        let t = c.on_angles(&angles(0.0), now).unwrap();
        assert_eq!(t.header.frame_id, "optitrack");
        assert!((t.pose.position.x - 1.0).abs() < 1e-12);
        // Stale pelvis: back to the URDF root.
        let later = now + Duration::from_millis(200);
        assert_eq!(c.tick(later), Some(true));
        assert_eq!(
            c.on_angles(&angles(0.0), later).unwrap().header.frame_id,
            URDF_ROOT
        );
        let d = c.diagnostics(later);
        assert_eq!(d.status[1].level, diagnostics::WARN);
    }

    #[test]
    fn rejections_are_counted_and_warn() {
        let mut c = core(0.02);
        let mut bad = angles(0.0);
        bad.knee_varus = f64::NAN;
        assert_eq!(
            c.on_angles(&bad, Instant::now()).unwrap_err().field(),
            "knee_varus"
        );
        let js = JointState {
            name: vec!["knee_flexion".into(), "x".into()],
            position: vec![0.0, 0.0],
            ..Default::default()
        };
        assert_eq!(
            c.on_joint_state(&js, Instant::now()).unwrap_err().field(),
            "name"
        );
        let d = c.diagnostics(Instant::now());
        assert_eq!(d.status[0].level, diagnostics::WARN);
        assert_eq!(c.commands.rejected, 2);
        // A big but valid step.
        assert_eq!(
            c.on_angles(&angles(1.0), Instant::now())
                .unwrap_err()
                .field(),
            "max_foot_step"
        );
    }

    #[test]
    fn a_target_that_was_not_sent_is_not_the_step_reference() {
        // Knee flexion swings the foot, 0.372 m below the knee, on a chord 2 L sin(θ/2):
        // 0.04 rad is 14.88 mm from the straight leg and 0.08 rad 29.75 mm, with a
        // 20 mm limit.
        let chord = |t: f64| 2.0 * 0.372 * (t / 2.0).sin();
        assert!(chord(0.04) < 0.02 && chord(0.08) > 0.02 && chord(0.08) - chord(0.04) < 0.02);
        let now = Instant::now();

        // Sent: 0.04 then 0.08 are each one step.
        let mut c = core(0.02);
        c.on_angles(&angles(0.04), now).unwrap();
        c.target_sent(true);
        c.on_angles(&angles(0.08), now).unwrap();

        // 0.04 accepted but not sent: 0.08 is two steps from the straight leg, the last
        // target that went out.
        let mut c = core(0.02);
        c.on_angles(&angles(0.04), now).unwrap();
        c.target_sent(false);
        let e = c.on_angles(&angles(0.08), now).unwrap_err();
        assert_eq!(e.field(), "max_foot_step");
        assert!(e.to_string().contains("straight leg"), "{e}");
        c.on_angles(&angles(0.04), now).unwrap();
        c.target_sent(true);
        c.on_angles(&angles(0.08), now).unwrap();
    }

    #[test]
    fn a_joint_state_merges_onto_the_last_target_sent() {
        let now = Instant::now();
        let mut c = core(0.02);
        let sent = c.on_angles(&angles(0.04), now).unwrap();
        c.target_sent(true);
        c.on_angles(&angles(0.08), now).unwrap();
        c.target_sent(false);
        let js = JointState {
            name: vec!["hip_adduction".into()],
            position: vec![0.0],
            ..Default::default()
        };
        // Knee flexion stays 0.04 (what went out), not 0.08.
        let t = c.on_joint_state(&js, now).unwrap();
        let (a, b) = (t.pose.position, sent.pose.position);
        assert!(
            (a.x - b.x).abs() < 1e-12 && (a.y - b.y).abs() < 1e-12 && (a.z - b.z).abs() < 1e-12
        );
    }

    #[test]
    fn nothing_panics_on_hostile_input() {
        let mut c = core(0.02);
        let now = Instant::now();
        for v in [f64::NAN, f64::INFINITY, -1e308, 1e308, 0.0] {
            let q = [v, v, v, v];
            for b in Body::ALL {
                c.on_pose(b, &pose(i64::MAX, "", [v, v, v], q), now);
                c.on_pose(b, &pose(i64::MIN, "", [v, v, v], [0.0, 0.0, 0.0, 1.0]), now);
            }
            let mut a = angles(v);
            a.procedure = "\0".repeat(3);
            let _ = c.on_angles(&a, now);
            let js = JointState {
                name: vec!["hip_flexion".into()],
                position: vec![v],
                ..Default::default()
            };
            let _ = c.on_joint_state(&js, now);
        }
        let _ = c.diagnostics(now);
    }
}
