//! The node's behaviour as plain Rust: messages in, messages out, no DDS. The handlers of
//! `io.rs` only move messages between DDS and these methods, so everything a surgical robot relies
//! on (what is refused, which frame a target is in, when tracking is stale) is tested
//! here without a network.

use std::time::Instant;

use nalgebra::{IsometryMatrix3, UnitQuaternion};

use super::command_clock::{CommandClock, Judged};
use super::commands::{Accepted, CommandGate, Placement, Rejection};
use super::diagnostics::{self, CommandStats, SendChange, TrackingOutputs};
use super::learning::Learner;
use super::messages::{
    DiagnosticArray, Header, JointState, KneeCalibration, LegJointAngles, ModelError, Point, Pose,
    PoseStamped, Quaternion, TFMessage, Time, Transform, TransformStamped,
};
use super::model::{BuildError, NodeModel, TargetFrame};
use super::param_gate;
use super::tracking::{Sample, TrackingState};
use crate::measure::{Body, RigidPose, TrackedPose};
use crate::model::{pelvis_from_w, JOINT_NAMES};
use crate::params::{Settings, Value};
use crate::urdf::ROOT_LINK;

/// What one tracked pose makes the node publish.
#[derive(Debug, Default)]
pub struct PoseOutputs {
    /// `<tracking frame> → pelvis`, from a pelvis pose taken (with `publish_tf`).
    pub pelvis_tf: Option<TFMessage>,
    /// Per sample the pose completed: model_error, joint_states and the measured chain's
    /// /tf (with `publish_tf`).
    pub samples: Vec<(ModelError, JointState, Option<TFMessage>)>,
}

/// What one foot target's send changes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TargetOutcome {
    /// The foot-target output's state: a run of unsent targets starts or ends.
    pub change: SendChange,
    /// `Some(resets so far)`: replace the writer now.
    pub reset: Option<u64>,
}

/// The node's behaviour: the settings and the model built from them (swapped whole when
/// a parameter set is accepted), and the state the messages change.
pub struct Core {
    settings: Settings,
    model: NodeModel,
    /// The node's name, which names its diagnostic statuses.
    name: String,
    /// Everything that changes as messages arrive.
    pub state: State,
}

/// The Data beside the [`NodeModel`]: what the messages change.
pub struct State {
    /// With `coupling.learn`: what the tracking teaches of this patient.
    learner: Option<Learner>,
    gate: CommandGate,
    /// The command stream's stamps against their arrivals.
    clock: CommandClock,
    tracking: TrackingState,
    /// Commands accepted and refused, and the foot-target sends.
    pub commands: CommandStats,
    /// The measurement outputs' sends.
    pub outputs: TrackingOutputs,
    /// The last accepted command, its arrival and its judged stamp, until its target is
    /// sent.
    pending: Option<(Accepted, Instant, Judged)>,
    samples: Vec<Sample>,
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
    /// A core for `settings`, its model built here (at start; later sets come built).
    pub fn new(settings: Settings, name: &str) -> Result<Self, BuildError> {
        let model = NodeModel::new(&settings)?;
        Ok(Self::with_model(settings, model, name))
    }

    /// A core for `settings` and the model built from them.
    pub fn with_model(settings: Settings, model: NodeModel, name: &str) -> Self {
        Self {
            state: State {
                learner: model.learner.clone(),
                tracking: TrackingState::new(
                    settings.config.tracking.pairing_tolerance,
                    settings.config.tracking.plausibility(),
                    settings.node.tracking_timeout,
                ),
                gate: CommandGate::new(),
                clock: CommandClock::new(),
                commands: CommandStats::default(),
                outputs: TrackingOutputs::default(),
                pending: None,
                samples: Vec::new(),
            },
            settings,
            model,
            name: name.to_owned(),
        }
    }

    /// The settings the node runs with.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The node's name, which names its diagnostic statuses.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The model the node runs with.
    pub fn model(&self) -> &NodeModel {
        &self.model
    }

    /// An accepted parameter set: applies from the next message on. The motion limits
    /// keep starting from the last published target, so a model change that would move
    /// the foot is judged as a move: a change bigger than the limits holds targets until
    /// a command within them arrives.
    pub fn apply(&mut self, accepted: param_gate::Accepted) {
        let param_gate::Accepted {
            settings, model, ..
        } = accepted;
        // Learning goes on across a change of a node limit, and starts again when the
        // model it learns under changes.
        if settings.config != self.settings.config
            || settings.node.learn != self.settings.node.learn
        {
            self.state.learner = model.learner.clone();
        }
        self.state.tracking.reconfigure(
            settings.config.tracking.pairing_tolerance,
            settings.config.tracking.plausibility(),
            settings.node.tracking_timeout,
        );
        self.model = model;
        self.settings = settings;
    }

    /// The URDF text of the model.
    pub fn urdf(&self) -> &str {
        &self.model.description.urdf
    }

    /// The frame id foot targets are published in.
    pub fn target_frame(&self) -> &str {
        self.model.target_frame.id()
    }

    /// The published frame from W now, and the measured foot in it.
    fn placement(&self, now: Instant) -> Result<Placement, Rejection> {
        let frame_from_w = match &self.model.target_frame {
            TargetFrame::Root(_) => pelvis_from_w(),
            TargetFrame::Tracker(want) => {
                let (pelvis, frame) = self.state.tracking.fresh_pelvis(now).ok_or_else(|| {
                    Rejection::PelvisStale {
                        frame: want.clone(),
                    }
                })?;
                if frame != want {
                    return Err(Rejection::PelvisFrame {
                        want: want.clone(),
                        got: frame.to_owned(),
                    });
                }
                self.model.measurer.tracking_from_w(pelvis)
            }
        };
        // The measured foot's position, and its orientation from the measured angles (the
        // knee translations turn nothing); only the first target is judged from it.
        let first = !self.state.gate.published();
        let measured_foot = first
            .then(|| self.state.tracking.fresh_measured_foot_w(now))
            .flatten()
            .map(|(p, angles)| {
                let m = &self.model.command.leg;
                let mut foot = m.foot_pose(&m.to_dh(&angles));
                foot.translation.vector = p;
                frame_from_w * foot
            });
        Ok(Placement {
            frame_from_w,
            measured_foot,
        })
    }

    /// `max_delay`: `command_max_delay` as a duration (the schema keeps it positive).
    fn max_delay(&self) -> std::time::Duration {
        std::time::Duration::try_from_secs_f64(self.settings.node.command_max_delay)
            .unwrap_or_default()
    }

    fn finish(
        &mut self,
        result: Result<(Accepted, Judged), Rejection>,
        stamp: Time,
        now: Instant,
    ) -> Result<PoseStamped, Rejection> {
        match result {
            Ok((acc, judged)) => {
                self.state.commands.accept();
                let msg = pose_msg(
                    Header {
                        stamp,
                        frame_id: self.target_frame().to_owned(),
                    },
                    &acc.target,
                );
                self.state.pending = Some((acc, now, judged));
                Ok(msg)
            }
            Err(e) => {
                self.state.commands.reject(e.field(), &e.to_string());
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
        let r = self
            .state
            .clock
            .judge(msg.header.stamp, now, self.max_delay())
            .map_err(Rejection::from)
            .and_then(|judged| {
                let place = self.placement(now)?;
                self.state
                    .gate
                    .check(
                        &self.model.command,
                        msg.anatomical(),
                        &msg.procedure,
                        &place,
                        now,
                    )
                    .map(|acc| (acc, judged))
            });
        self.finish(r, msg.header.stamp, now)
    }

    /// A `JointState` command by canonical joint names (the configured procedure).
    pub fn on_joint_state(
        &mut self,
        msg: &JointState,
        now: Instant,
    ) -> Result<PoseStamped, Rejection> {
        let r = self
            .state
            .clock
            .judge(msg.header.stamp, now, self.max_delay())
            .map_err(Rejection::from)
            .and_then(|judged| {
                let a = self
                    .state
                    .gate
                    .merge_joint_state(&msg.name, &msg.position)?;
                let place = self.placement(now)?;
                self.state
                    .gate
                    .check(&self.model.command, a, "", &place, now)
                    .map(|acc| (acc, judged))
            });
        self.finish(r, msg.header.stamp, now)
    }

    /// Whether the last accepted command's target went out (counted in
    /// `commands.targets`). Only a target that went out becomes the reference of the
    /// limits and of JointState merges: otherwise two accepted steps, the first never
    /// sent, would reach the robot as one jump of twice `max_foot_step`.
    pub fn target_sent(&mut self, sent: bool) {
        if let Some((acc, at, judged)) = self.state.pending.take() {
            if sent {
                self.state.gate.commit(&self.model.command, &acc, at);
                self.state.clock.accept(&judged, at);
            }
        }
    }

    /// What became of the last accepted command's target at `now`: the limits' reference
    /// if it went out ([`target_sent`](Self::target_sent)), counted, and whether the writer
    /// is to be replaced because its send window has stayed full for
    /// `target_writer_reset_after` (see [`diagnostics::SendStats::reset_due`]).
    pub fn target_outcome(&mut self, sent: bool, now: Instant) -> TargetOutcome {
        self.target_sent(sent);
        let targets = &mut self.state.commands.targets;
        let change = targets.record(sent, now);
        let after =
            std::time::Duration::try_from_secs_f64(self.settings.node.target_writer_reset_after)
                .unwrap_or_default();
        let reset = targets.reset_due(now, after).then_some(targets.resets);
        TargetOutcome { change, reset }
    }

    /// The URDF's fixed joints for /tf_static (`None` with `publish_tf` off).
    pub fn static_tf(&self) -> Option<TFMessage> {
        let n = &self.settings.node;
        n.publish_tf.then(|| TFMessage {
            transforms: self
                .model
                .description
                .tree
                .fixed()
                .map(|(parent, child, t)| self.transform(Time::now(), parent, child, &t))
                .collect(),
        })
    }

    fn transform(
        &self,
        stamp: Time,
        parent: &str,
        child: &str,
        t: &IsometryMatrix3<f64>,
    ) -> TransformStamped {
        let prefix = &self.settings.node.frame_prefix;
        TransformStamped {
            header: Header {
                stamp,
                frame_id: format!("{prefix}{parent}"),
            },
            child_frame_id: format!("{prefix}{child}"),
            transform: Transform::from(t),
        }
    }

    /// `<tracking frame> → pelvis` on /tf from a pelvis pose and the calibration, so a
    /// target in the tracker's frame can be related to the URDF whenever it can be made.
    fn pelvis_tf(&self, stamp_ns: i64, pelvis: &RigidPose, frame: &str) -> TFMessage {
        let root = self.model.measurer.tracking_from_w(pelvis) * pelvis_from_w().inverse();
        let mut t = self.transform(Time::from_nanos(stamp_ns), "", ROOT_LINK, &root);
        t.header.frame_id = frame.to_owned();
        TFMessage {
            transforms: vec![t],
        }
    }

    /// The measured leg as robot_state_publisher would put it on /tf: every moving URDF
    /// joint at the measured values.
    fn sample_tf(&self, s: &Sample) -> TFMessage {
        let stamp = Time::from_nanos(s.stamp_ns);
        let mut transforms = Vec::with_capacity(JOINT_NAMES.len());
        self.model
            .description
            .tree
            .moving(&s.measurement.angles, |parent, child, t| {
                transforms.push(self.transform(stamp, parent, child, t))
            });
        TFMessage { transforms }
    }

    /// A tracked pose: with `publish_tf`, the pelvis's /tf from a pelvis pose taken; the
    /// `ModelError`, measured `JointState` and (with `publish_tf`) the measured chain's /tf
    /// of every sample it completes.
    pub fn on_pose(&mut self, body: Body, msg: &PoseStamped, now: Instant) -> PoseOutputs {
        let p = &msg.pose;
        let pose = TrackedPose {
            stamp_ns: msg.header.stamp.to_nanos(),
            frame_id: msg.header.frame_id.clone(),
            position: [p.position.x, p.position.y, p.position.z],
            orientation: [
                p.orientation.x,
                p.orientation.y,
                p.orientation.z,
                p.orientation.w,
            ],
            tag: now,
        };
        let stamp_ns = pose.stamp_ns;
        self.state.samples.clear();
        let taken =
            self.state
                .tracking
                .push(body, pose, &self.model.measurer, &mut self.state.samples);
        let pelvis_tf = if body == Body::Pelvis && taken && self.settings.node.publish_tf {
            // A pelvis pose that was taken but does not make a rigid pose is no longer fresh.
            self.state
                .tracking
                .fresh_pelvis(now)
                .map(|(p, frame)| self.pelvis_tf(stamp_ns, p, frame))
        } else {
            None
        };
        let mut samples = Vec::with_capacity(self.state.samples.len());
        for s in &self.state.samples {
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
            let tf = self.settings.node.publish_tf.then(|| self.sample_tf(s));
            let mut error = ModelError::from_measurement(header, &s.measurement);
            // A sample the learned model cannot measure keeps the configured coupled error.
            if let Some(learned) = self.state.learner.as_mut().and_then(|l| l.update(s)) {
                error.set_coupled(&learned);
            }
            samples.push((error, joints, tf));
        }
        PoseOutputs { pelvis_tf, samples }
    }

    /// With learning on, once a second: the learned hip center and curves take over
    /// `model_error`'s coupled error (commands, joint states and /tf keep the configured
    /// model until the estimate is applied), and the estimate to publish.
    pub fn learn_tick(&mut self) -> Option<KneeCalibration> {
        let l = self.state.learner.as_mut()?;
        let e = l.tick();
        Some(l.message(&e, Time::now()))
    }

    /// The parameters `~/apply_calibration` would set, or why not.
    pub fn calibration_request(&self) -> Result<Vec<(String, Value)>, String> {
        let l = self.state.learner.as_ref().ok_or_else(|| {
            "coupling.learn is false: nothing has been learned (set it true and sweep the leg)"
                .to_owned()
        })?;
        l.parameters(&l.estimate())
    }

    /// A message on a command topic (an index into [`diagnostics::COMMAND_TOPICS`]) that
    /// did not decode.
    pub fn malformed_command(&mut self, topic: usize, why: &str) {
        self.state.commands.malformed(topic, why);
    }

    /// A message on a tracking topic that did not decode.
    pub fn malformed_pose(&mut self, body: Body, why: &str, now: Instant) {
        self.state.tracking.malformed(body, why, now);
    }

    /// Tracking faults (time faults, refused frames, full queues, malformed messages)
    /// since the last call: (kind, what), for throttled logging.
    pub fn tracking_faults(&mut self) -> Vec<(&'static str, String)> {
        self.state.tracking.take_faults()
    }

    /// Staleness check: `Some(stale)` when tracking went stale or fresh again.
    pub fn tick(&mut self, now: Instant) -> Option<bool> {
        self.state.tracking.tick(now)
    }

    /// When [`tick`](Self::tick) must run next without a new pose (`None`: no need).
    pub fn next_tick(&self, now: Instant) -> Option<Instant> {
        self.state.tracking.next_check(now)
    }

    /// The `/diagnostics` message at `now`: the commands, tracking and calibration
    /// statuses, with staleness and counters.
    pub fn diagnostics(&self, now: Instant) -> DiagnosticArray {
        let stale = self.state.tracking.stale_bodies(now);
        diagnostics::array(
            Time::now(),
            vec![
                diagnostics::commands_status(
                    &self.name,
                    &self.state.commands,
                    stale.iter().any(|s| *s),
                ),
                diagnostics::tracking_status(
                    &self.name,
                    &self.state.tracking.counts,
                    stale,
                    self.state.tracking.last_invalid,
                    self.state.tracking.fault_active(now),
                    &self.state.outputs,
                ),
                diagnostics::calibration_status(
                    &self.name,
                    self.state.learner.as_ref().map(|l| diagnostics::Learning {
                        samples: l.samples(),
                        outliers: l.outliers(),
                        applicable: self.calibration_request().map(|_| ()),
                    }),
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

    const L10: f64 = 0.372;

    fn settings(step: f64) -> Settings {
        let mut s = Settings::defaults();
        s.node.limits.max_foot_step = step;
        s
    }

    /// `s` as the parameter gate hands an accepted set over.
    fn accepted(s: Settings) -> param_gate::Accepted {
        param_gate::Accepted {
            model: NodeModel::new(&s).unwrap(),
            settings: s,
            changed: Vec::new(),
        }
    }

    fn core(step: f64) -> Core {
        Core::new(settings(step), "leg_dh").unwrap()
    }

    fn in_world() -> Core {
        let mut s = settings(0.02);
        s.node.foot_target_frame = "world".into();
        Core::new(s, "leg_dh").unwrap()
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

    const ID: [f64; 4] = [0.0, 0.0, 0.0, 1.0];

    /// The straight leg tracked with its pelvis body at `at` (identity calibration).
    fn track(c: &mut Core, stamp: i64, frame: &str, at: [f64; 3], q: [f64; 4], now: Instant) {
        c.on_pose(Body::Pelvis, &pose(stamp, frame, at, q), now);
        c.on_pose(Body::Femur, &pose(stamp, frame, at, ID), now);
        let tibia = [at[0], at[1], at[2] - 0.453];
        c.on_pose(Body::Tibia, &pose(stamp, frame, tibia, ID), now);
    }

    /// The stamp a controller on our clock would give a command it sends at `now`.
    fn stamp_at(now: Instant) -> Time {
        static EPOCH: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
        let epoch =
            *EPOCH.get_or_init(|| now.checked_sub(Duration::from_secs(1000)).unwrap_or(now));
        Time::from_nanos(1_000_000_000 + now.saturating_duration_since(epoch).as_nanos() as i64)
    }

    fn stamped(mut m: LegJointAngles, now: Instant) -> LegJointAngles {
        m.header.stamp = stamp_at(now);
        m
    }

    fn js_at(mut m: JointState, now: Instant) -> JointState {
        m.header.stamp = stamp_at(now);
        m
    }

    fn sec(t: Instant, s: u64) -> Instant {
        t + Duration::from_secs(s)
    }

    #[test]
    fn targets_are_in_the_urdf_root_and_keep_the_stamp() {
        let mut c = core(0.02);
        let now = Instant::now();
        let t = c.on_angles(&stamped(angles(0.05), now), now).unwrap();
        assert_eq!(t.header.frame_id, ROOT_LINK);
        assert_eq!(t.header.stamp, stamp_at(now));
        // Knee flexion swings the foot back: posterior is -x in the URDF root.
        assert!((t.pose.position.x + L10 * 0.05f64.sin()).abs() < 1e-12);
        let mut zero = angles(0.05);
        zero.header.stamp = Time::default();
        assert_eq!(c.on_angles(&zero, now).unwrap_err().field(), "header.stamp");
    }

    #[test]
    fn the_frame_never_follows_the_pelvis_tracking() {
        let mut c = core(0.02);
        let now = Instant::now();
        track(&mut c, 1, "optitrack", [1.0, 0.0, 0.0], ID, now);
        let t = c.on_angles(&stamped(angles(0.0), now), now).unwrap();
        assert_eq!(t.header.frame_id, ROOT_LINK);
        assert!((t.pose.position.z + 0.825).abs() < 1e-12 && t.pose.position.x.abs() < 1e-12);
        let later = now + Duration::from_millis(200);
        assert!(c.state.tracking.is_stale(later));
        assert_eq!(
            c.on_angles(&stamped(angles(0.0), later), later)
                .unwrap()
                .header
                .frame_id,
            ROOT_LINK
        );
        // A frame prefix names the same root.
        let mut s = settings(0.02);
        s.node.frame_prefix = "left/".into();
        let mut c = Core::new(s, "left_leg").unwrap();
        assert_eq!(
            c.on_angles(&stamped(angles(0.0), now), now)
                .unwrap()
                .header
                .frame_id,
            "left/pelvis"
        );
        assert_eq!(c.diagnostics(now).status[0].name, "left_leg: commands");
    }

    #[test]
    fn in_the_trackers_frame_a_target_needs_a_fresh_pelvis_in_that_frame() {
        let mut c = in_world();
        let now = Instant::now();
        let e = c.on_angles(&stamped(angles(0.0), now), now).unwrap_err();
        assert_eq!(e.field(), "foot_target_frame");
        assert!(e.to_string().contains("pelvis tracking is stale"), "{e}");
        track(&mut c, 1, "world", [1.0, 2.0, 3.0], ID, now);
        let t = c.on_angles(&stamped(angles(0.0), now), now).unwrap();
        assert_eq!(t.header.frame_id, "world");
        let p = t.pose.position;
        assert!((p.x - 1.0).abs() < 1e-12 && (p.y - 2.0).abs() < 1e-12);
        assert!((p.z - (3.0 - 0.825)).abs() < 1e-12);
        c.target_sent(true);
        let later = now + Duration::from_millis(200);
        let e = c
            .on_angles(&stamped(angles(0.0), later), later)
            .unwrap_err();
        assert!(e.to_string().contains("pelvis tracking is stale"), "{e}");
        // Fresh, but in another frame.
        track(&mut c, 2, "optitrack", [1.0, 2.0, 3.0], ID, later);
        let e = c
            .on_angles(&stamped(angles(0.0), later), later)
            .unwrap_err();
        assert!(e.to_string().contains("'optitrack'"), "{e}");
        assert_eq!(c.state.commands.rejected, 3);
    }

    #[test]
    fn a_pelvis_outlier_is_a_move_the_limits_refuse() {
        let mut c = in_world();
        let now = Instant::now();
        track(&mut c, 1, "world", [1.0, 2.0, 3.0], ID, now);
        c.on_angles(&stamped(angles(0.0), now), now).unwrap();
        c.target_sent(true);
        // 1.5 m away (inside the 5 m workspace) and turned half a turn about z.
        let t1 = sec(now, 1);
        track(
            &mut c,
            2,
            "world",
            [-0.5, 2.0, 3.0],
            [0.0, 0.0, 1.0, 0.0],
            t1,
        );
        let e = c.on_angles(&stamped(angles(0.0), t1), t1).unwrap_err();
        match e {
            super::super::commands::Rejection::Step { distance, .. } => {
                assert!((distance - 1.5).abs() < 1e-9, "{distance}")
            }
            e => panic!("{e}"),
        }
    }

    #[test]
    fn the_first_target_is_judged_against_the_measured_foot_pose() {
        // The straight leg tracked; a first command that turns the foot about its own
        // axis by 0.69 + 0.52 = 1.21 rad and moves it 0 m.
        let mut s = settings(0.02);
        for j in [Joint::HipRotation, Joint::KneeRotation] {
            s.config.limits.0[j.index()] = crate::model::Limit {
                lower: -1.0,
                upper: 1.0,
            };
        }
        let mut c = Core::new(s, "leg_dh").unwrap();
        let now = Instant::now();
        track(&mut c, 1, "world", [1.0, 2.0, 3.0], ID, now);
        let mut turn = stamped(angles(0.0), now);
        turn.hip_rotation = 0.69;
        turn.knee_rotation = 0.52;
        let e = c.on_angles(&turn, now).unwrap_err();
        assert_eq!(e.field(), "max_foot_rotation_step");
        assert!(e.to_string().contains("the measured foot"), "{e}");
        assert!(e.to_string().contains("1.21"), "{e}");
        // Within the rotation step of the measured foot it goes out.
        let mut small = stamped(angles(0.0), now);
        small.hip_rotation = 0.09;
        c.on_angles(&small, now).unwrap();
    }

    #[test]
    fn command_stamps_are_judged_against_the_stream() {
        let mut c = core(0.02);
        let t0 = Instant::now();
        let ms = |k: u64| t0 + Duration::from_millis(k);
        let send = |c: &mut Core, knee: f64, stamp: Time, at: Instant| {
            let mut m = angles(knee);
            m.header.stamp = stamp;
            let r = c.on_angles(&m, at);
            c.target_sent(r.is_ok());
            r.map(|t| t.header.stamp).map_err(|e| e.field())
        };
        // A stream stamped on our clock, 1 ms of network delay.
        for k in 0..10u64 {
            let at = ms(10 * k + 1);
            let stamp = stamp_at(ms(10 * k));
            assert_eq!(send(&mut c, 0.0, stamp, at), Ok(stamp));
        }
        let cases = [
            // Sent at 100 ms, arriving 200 ms late.
            (stamp_at(ms(100)), ms(300), "command_max_delay"),
            // Repeated, and a second backwards.
            (stamp_at(ms(90)), ms(301), "header.stamp"),
            (
                Time::from_nanos(stamp_at(ms(90)).to_nanos() - 1_000_000_000),
                ms(302),
                "header.stamp",
            ),
            (Time::default(), ms(303), "header.stamp"),
            (
                Time {
                    sec: 5,
                    nanosec: 4_000_000_000,
                },
                ms(304),
                "header.stamp",
            ),
        ];
        for (stamp, at, field) in cases {
            assert_eq!(send(&mut c, 0.0, stamp, at), Err(field), "{stamp:?}");
        }
        assert_eq!(c.state.commands.rejected, 5);
        // The stream goes on.
        assert!(send(&mut c, 0.0, stamp_at(ms(305)), ms(306)).is_ok());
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
        let now = Instant::now();
        assert_eq!(
            c.on_joint_state(&js_at(js, now), now).unwrap_err().field(),
            "name"
        );
        assert_eq!(
            c.on_joint_state(&js_at(JointState::default(), now), now)
                .unwrap_err()
                .field(),
            "name"
        );
        let d = c.diagnostics(Instant::now());
        assert_eq!(d.status[0].level, diagnostics::WARN);
        assert_eq!(c.state.commands.rejected, 3);
        assert_eq!(
            c.on_angles(&stamped(angles(1.0), Instant::now()), Instant::now())
                .unwrap_err()
                .field(),
            "max_foot_step"
        );
    }

    #[test]
    fn a_target_that_was_not_sent_is_not_the_reference() {
        // 0.04 rad is a 14.88 mm chord from the straight leg, 0.08 rad 29.75 mm.
        let chord = |t: f64| 2.0 * L10 * (t / 2.0).sin();
        assert!(chord(0.04) < 0.02 && chord(0.08) > 0.02 && chord(0.08) - chord(0.04) < 0.02);
        let now = Instant::now();
        let mut c = core(0.02);
        c.on_angles(&stamped(angles(0.04), now), now).unwrap();
        c.target_sent(true);
        c.on_angles(&stamped(angles(0.08), sec(now, 1)), sec(now, 1))
            .unwrap();

        let mut c = core(0.02);
        c.on_angles(&stamped(angles(0.04), now), now).unwrap();
        c.target_sent(false);
        let e = c
            .on_angles(&stamped(angles(0.08), sec(now, 1)), sec(now, 1))
            .unwrap_err();
        assert_eq!(e.field(), "max_foot_step");
        assert!(e.to_string().contains("straight leg"), "{e}");
        c.on_angles(&stamped(angles(0.04), sec(now, 2)), sec(now, 2))
            .unwrap();
        c.target_sent(true);
        c.on_angles(&stamped(angles(0.08), sec(now, 3)), sec(now, 3))
            .unwrap();
    }

    #[test]
    fn a_target_window_full_for_the_reset_time_replaces_the_writer_once() {
        let t = Instant::now();
        let mut s = settings(0.02);
        s.node.target_writer_reset_after = 5.0;
        let mut c = Core::new(s, "leg_dh").unwrap();
        let send = |c: &mut Core, at: Instant, sent: bool| {
            c.on_angles(&stamped(angles(0.0), at), at).unwrap();
            c.target_outcome(sent, at)
        };
        let first = send(&mut c, t, false);
        assert_eq!(
            (first.change, first.reset),
            (SendChange::StartedFailing, None)
        );
        assert_eq!(send(&mut c, sec(t, 4), false).reset, None);
        assert_eq!(send(&mut c, sec(t, 5), false).reset, Some(1));
        // The replacement gets its own 5 s.
        assert_eq!(send(&mut c, sec(t, 9), false).reset, None);
        let back = send(&mut c, sec(t, 10), true);
        assert_eq!((back.change, back.reset), (SendChange::Recovered(4), None));
        assert_eq!(c.state.commands.targets.not_sent, 4);
    }

    #[test]
    fn a_joint_state_merges_onto_the_last_target_sent() {
        let now = Instant::now();
        let mut c = core(0.02);
        let sent = c.on_angles(&stamped(angles(0.04), now), now).unwrap();
        c.target_sent(true);
        c.on_angles(&stamped(angles(0.08), sec(now, 1)), sec(now, 1))
            .unwrap();
        c.target_sent(false);
        let js = JointState {
            name: vec!["hip_adduction".into()],
            position: vec![0.0],
            ..Default::default()
        };
        // Knee flexion stays 0.04 (what went out), not 0.08.
        let t = c
            .on_joint_state(&js_at(js, sec(now, 2)), sec(now, 2))
            .unwrap();
        let (a, b) = (t.pose.position, sent.pose.position);
        assert!(
            (a.x - b.x).abs() < 1e-12 && (a.y - b.y).abs() < 1e-12 && (a.z - b.z).abs() < 1e-12
        );
    }

    #[test]
    fn a_model_change_is_judged_as_a_move_from_the_last_published_target() {
        let now = Instant::now();
        let mut c = core(0.02);
        c.on_angles(&stamped(angles(0.0), now), now).unwrap();
        c.target_sent(true);
        let mut s = c.settings().clone();
        s.config.femur_length = 0.60;
        c.apply(accepted(s));
        // The same command: the foot is 0.147 m lower in the new model.
        let e = c
            .on_angles(&stamped(angles(0.0), sec(now, 1)), sec(now, 1))
            .unwrap_err();
        match e {
            super::super::commands::Rejection::Step { distance, .. } => {
                assert!((distance - 0.147).abs() < 1e-12, "{distance}")
            }
            e => panic!("{e}"),
        }
    }

    #[test]
    fn tf_composes_from_the_tracking_frame_to_the_tracked_foot() {
        let mut c = core(0.02);
        let now = Instant::now();
        // Pelvis body at (1, 2, 3) turned 90 deg about z; the straight leg below it.
        let q = [
            0.0,
            0.0,
            std::f64::consts::FRAC_1_SQRT_2,
            std::f64::consts::FRAC_1_SQRT_2,
        ];
        // The pelvis pose alone puts the tracking frame -> pelvis on /tf.
        let root = c
            .on_pose(Body::Pelvis, &pose(7, "world", [1.0, 2.0, 3.0], q), now)
            .pelvis_tf
            .unwrap();
        assert_eq!(root.transforms.len(), 1);
        assert_eq!(root.transforms[0].header.frame_id, "world");
        assert_eq!(root.transforms[0].child_frame_id, "pelvis");
        let femur = c.on_pose(Body::Femur, &pose(7, "world", [1.0, 2.0, 3.0], q), now);
        assert!(femur.pelvis_tf.is_none() && femur.samples.is_empty());
        let out = c.on_pose(
            Body::Tibia,
            &pose(7, "world", [1.0, 2.0, 3.0 - 0.453], q),
            now,
        );
        let tf = out.samples[0].2.as_ref().unwrap();
        assert!(tf.transforms.iter().all(|t| t.child_frame_id != "pelvis"));
        assert!(tf
            .transforms
            .iter()
            .chain(&root.transforms)
            .all(|t| t.header.stamp == Time::from_nanos(7)));
        // Walk from the root to `foot` through /tf and /tf_static.
        let statics = c.static_tf().unwrap();
        let all: Vec<&TransformStamped> = tf
            .transforms
            .iter()
            .chain(&root.transforms)
            .chain(&statics.transforms)
            .collect();
        let iso = |t: &TransformStamped| {
            let r = &t.transform.rotation;
            let v = &t.transform.translation;
            IsometryMatrix3::from_parts(
                nalgebra::Translation3::new(v.x, v.y, v.z),
                UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(r.w, r.x, r.y, r.z))
                    .to_rotation_matrix(),
            )
        };
        let mut frame = "foot".to_owned();
        let mut chain = IsometryMatrix3::identity();
        while frame != "world" {
            let t = all.iter().find(|t| t.child_frame_id == frame).unwrap();
            chain = iso(t) * chain;
            frame = t.header.frame_id.clone();
        }
        let foot = chain.translation.vector;
        assert!(
            (foot - nalgebra::Vector3::new(1.0, 2.0, 3.0 - 0.825)).norm() < 1e-12,
            "{foot}"
        );
        // A pelvis pose that is no rigid pose, or one refused for its stamp, puts nothing.
        let bad = pose(8, "world", [1.0, 2.0, f64::NAN], q);
        assert!(c.on_pose(Body::Pelvis, &bad, now).pelvis_tf.is_none());
        let repeated = pose(7, "world", [1.0, 2.0, 3.0], q);
        assert!(c.on_pose(Body::Pelvis, &repeated, now).pelvis_tf.is_none());
    }

    fn value<'a>(d: &'a DiagnosticArray, status: usize, key: &str) -> &'a str {
        let v = d.status[status].values.iter().find(|v| v.key == key);
        v.map_or("", |v| v.value.as_str())
    }

    const STEP: i64 = 10_000_000;

    /// Pelvis, femur and tibia bodies of the straight leg with the pelvis at (1, 2, 3),
    /// the femur and tibia bodies moved up by `dz_femur` and `dz_tibia`.
    fn leg(dz_femur: f64, dz_tibia: f64) -> [[f64; 3]; 3] {
        [
            [1.0, 2.0, 3.0],
            [1.0, 2.0, 3.0 + dz_femur],
            [1.0, 2.0, 3.0 - 0.453 + dz_tibia],
        ]
    }

    #[test]
    fn implausible_tracking_puts_nothing_out_and_teaches_nothing() {
        let mut s = settings(0.02);
        s.node.foot_target_frame = "world".into();
        s.node.learn = true;
        let mut c = Core::new(s, "leg_dh").unwrap();
        let now = Instant::now();
        // Stamps 10 ms apart (beyond the pairing tolerance: poses left without partners
        // never pair with the next instant's). The straight leg with the pelvis body at (1, 2, 3): measured, the reference.
        track(&mut c, STEP, "world", [1.0, 2.0, 3.0], ID, now);
        assert_eq!(c.state.tracking.counts.measured, 1);
        let learned = c.state.learner.as_ref().unwrap().samples();
        // The samples the poses complete, and whether the pelvis went on /tf.
        let refused = |c: &mut Core, stamp: i64, at: [[f64; 3]; 3]| -> (usize, bool) {
            let (mut out, mut pelvis_tf) = (0, false);
            for (body, p) in Body::ALL.into_iter().zip(at) {
                let o = c.on_pose(body, &pose(stamp * STEP, "world", p, ID), now);
                pelvis_tf |= o.pelvis_tf.is_some();
                out += o.samples.len();
            }
            (out, pelvis_tf)
        };
        // Every body 1e300 m out: three poses refused before pairing, the pelvis not taken.
        assert_eq!(refused(&mut c, 2, [[1e300, 0.0, 1e300]; 3]), (0, false));
        assert_eq!(c.state.tracking.counts.outside_workspace, 3);
        // The pelvis taken last is still the one at (1, 2, 3): a target is placed there.
        let t = c.on_angles(&angles(0.0), now).unwrap();
        let p = t.pose.position;
        assert!(
            (p.x - 1.0).abs() < 1e-9 && (p.y - 2.0).abs() < 1e-9,
            "{p:?}"
        );
        assert!((p.z - (3.0 - 0.825)).abs() < 1e-9, "{p:?}");
        // A tibia 1e15 m off: that pose refused; pelvis and femur find no partner.
        let mut far = leg(0.0, 0.0);
        far[2][2] -= 1e15;
        let before = c.state.tracking.counts.clone();
        assert_eq!(refused(&mut c, 3, far).0, 0);
        assert_eq!(c.state.tracking.counts.outside_workspace, 4);
        assert_eq!(c.state.tracking.counts.measured, before.measured);
        // The femur body 30 mm up its shaft: femur length 453 − 30 mm, tibia 453 + 30 mm
        // from the condyle center; the femur rule names it first. Then the tibia body 30 mm
        // down the shank, the femur where it belongs: the tibia 402 mm long. (The pelvis
        // pose is plausible by itself and goes on /tf; the sample is what is refused.)
        assert_eq!(refused(&mut c, 4, leg(0.030, 0.0)).0, 0);
        assert_eq!(c.state.tracking.counts.femur_length_mismatch, 1);
        let fault = &c.state.tracking.counts.last_fault;
        assert!(fault.starts_with("femur length 423.0 mm"), "{fault}");
        assert_eq!(refused(&mut c, 5, leg(0.0, -0.030)).0, 0);
        assert_eq!(c.state.tracking.counts.tibia_length_mismatch, 1);
        let fault = &c.state.tracking.counts.last_fault;
        assert!(fault.starts_with("tibia length 402.0 mm"), "{fault}");
        assert_eq!(c.state.tracking.counts.measured, 1);
        assert_eq!(c.state.tracking.counts.rejected, 0);
        assert_eq!(c.state.learner.as_ref().unwrap().samples(), learned);
        let d = c.diagnostics(now);
        assert_eq!(d.status[1].level, diagnostics::WARN);
        assert_eq!(value(&d, 1, "outside_workspace"), "4");
        assert_eq!(value(&d, 1, "femur_length_mismatch"), "1");
        assert_eq!(value(&d, 1, "tibia_length_mismatch"), "1");
        let kinds: Vec<_> = c.tracking_faults().into_iter().map(|(k, _)| k).collect();
        for k in [
            "outside_workspace",
            "femur_length_mismatch",
            "tibia_length_mismatch",
        ] {
            assert!(kinds.contains(&k), "{kinds:?}");
        }
        // 14 mm off is within the 15 mm default: measured, with its /tf.
        let mut out = Vec::new();
        for (body, p) in Body::ALL.into_iter().zip(leg(0.0, -0.014)) {
            out.extend(
                c.on_pose(body, &pose(6 * STEP, "world", p, ID), now)
                    .samples,
            );
        }
        assert_eq!(out.len(), 1);
        assert!(out[0].2.is_some());
        assert_eq!(c.state.learner.as_ref().unwrap().samples(), learned + 1);
    }

    #[test]
    fn learning_reports_what_is_missing_and_never_moves_a_target() {
        let mut s = settings(0.02);
        s.node.learn = true;
        let mut c = Core::new(s, "leg_dh").unwrap();
        let now = Instant::now();
        let before = c.on_angles(&stamped(angles(0.01), now), now).unwrap();
        c.target_sent(true);
        for k in 1..=50 {
            track(&mut c, k, "world", [0.0, 0.0, 0.0], ID, now);
        }
        let msg = c.learn_tick().unwrap();
        assert_eq!(msg.samples, 50);
        assert!(
            !msg.hip_center_valid,
            "a still leg determines no hip center"
        );
        assert!(msg.status.contains("SCoRE needs"), "{}", msg.status);
        let e = c.calibration_request().unwrap_err();
        assert!(e.contains("SCoRE needs"), "{e}");
        // The learned curves only change model_error; a command gives the same target.
        let after = c
            .on_angles(&stamped(angles(0.01), sec(now, 1)), sec(now, 1))
            .unwrap();
        assert_eq!(before.pose, after.pose);
        let d = c.diagnostics(now);
        assert_eq!(d.status[2].name, "leg_dh: calibration");
        assert!(
            d.status[2].message.contains("not applicable: "),
            "{}",
            d.status[2].message
        );
        // Off: nothing to apply, said so.
        let c = core(0.02);
        assert!(c
            .calibration_request()
            .unwrap_err()
            .contains("coupling.learn is false"));
    }

    /// Feeds `samples` to both cores, the first (learning) one ticking once a second, and
    /// checks that both publish the same measurement. Returns their coupled error norms.
    fn feed(
        cores: &mut [&mut Core; 2],
        samples: &[crate::sim::Sample],
        now: Instant,
    ) -> [Vec<f64>; 2] {
        let mut norms = [Vec::new(), Vec::new()];
        for (i, s) in samples.iter().enumerate() {
            if i % 120 == 0 {
                cores[0].learn_tick();
            }
            let mut outs = [Vec::new(), Vec::new()];
            for (k, c) in cores.iter_mut().enumerate() {
                for (body, b) in Body::ALL.into_iter().zip(s.tracked) {
                    let t = b.translation.vector;
                    let q = b.rotation;
                    let msg = pose(s.stamp_ns, "world", [t.x, t.y, t.z], [q.i, q.j, q.k, q.w]);
                    outs[k].extend(c.on_pose(body, &msg, now).samples);
                }
            }
            assert_eq!(outs[0].len(), 1, "sample {i} measured once");
            let [(e0, j0, tf0), (e1, j1, tf1)] = [outs[0][0].clone(), outs[1][0].clone()];
            // What the node publishes as measured stays on the configured model.
            assert_eq!(j0, j1, "sample {i}: joint states");
            assert_eq!(tf0, tf1, "sample {i}: /tf");
            assert_eq!(e0.knee_error, e1.knee_error, "sample {i}");
            assert_eq!(e0.foot_error, e1.foot_error, "sample {i}");
            assert_eq!(e0.measured_angles, e1.measured_angles, "sample {i}");
            norms[0].push(e0.foot_error_coupled_norm);
            norms[1].push(e1.foot_error_coupled_norm);
        }
        norms
    }

    fn max(v: &[f64]) -> f64 {
        v.iter().copied().fold(0.0, f64::max)
    }

    #[test]
    fn learning_changes_only_the_coupled_error_and_outlives_a_node_limit_change() {
        use crate::sim::{Preset, Session, SimOptions};
        let session = Session::new(SimOptions {
            duration: 70.0,
            ..Preset::Unseen.options()
        })
        .unwrap();
        let samples: Vec<_> = session.samples().collect();
        let mut s = Settings::defaults();
        s.config = session.config().clone();
        let mut l = s.clone();
        l.node.learn = true;
        let mut off = Core::new(s, "leg_dh").unwrap();
        let mut on = Core::new(l.clone(), "leg_dh").unwrap();
        let now = Instant::now();
        let command = angles(0.05);
        let first = on.on_angles(&stamped(command.clone(), now), now).unwrap();
        on.target_sent(true);

        let (sweep, rest) = samples.split_at(60 * 120);
        let norms = feed(&mut [&mut on, &mut off], sweep, now);
        let learned = on.learn_tick().unwrap();
        assert!(learned.hip_center_valid, "{}", learned.status);
        assert!(learned.status.is_empty(), "{}", learned.status);
        let ct = session.config().calibration.hip_center;
        let hip = nalgebra::Vector3::new(
            learned.hip_center.x,
            learned.hip_center.y,
            learned.hip_center.z,
        );
        assert!((hip - ct).norm() > 2e-3, "the CT hip center is mm off");
        // The last 10 s of the sweep: the learned model's error against the configured one.
        let tail = 50 * 120;
        assert!(
            max(&norms[0][tail..]) < 1.5e-3,
            "{}",
            max(&norms[0][tail..])
        );
        assert!(max(&norms[1][tail..]) > 5e-3, "{}", max(&norms[1][tail..]));

        // A node-only limit changes; the learned model stays what it was.
        let mut changed = l;
        changed.node.limits.max_foot_step = 0.03;
        on.apply(accepted(changed));
        let norms = feed(&mut [&mut on, &mut off], rest, now);
        assert!(max(&norms[0]) < 1.5e-3, "{}", max(&norms[0]));
        let after = on.learn_tick().unwrap();
        assert_eq!(
            (after.hip_center.x, after.hip_center.y, after.hip_center.z),
            (
                learned.hip_center.x,
                learned.hip_center.y,
                learned.hip_center.z
            )
        );

        // Commands never change by themselves.
        let later = sec(now, 1);
        let again = on
            .on_angles(&stamped(command.clone(), later), later)
            .unwrap();
        assert_eq!(first.pose, again.pose);
        assert_eq!(
            off.on_angles(&stamped(command, later), later).unwrap().pose,
            first.pose
        );
    }

    #[test]
    fn a_target_frame_that_is_one_of_the_legs_links_is_refused() {
        // A link's own name, or prefixed: either would be read as the leg's frame.
        for (prefix, frame) in [
            ("", "femur"),
            ("", "foot"),
            ("r_", "r_tibia"),
            ("r_", "femur"),
        ] {
            let mut s = settings(0.02);
            s.node.frame_prefix = prefix.into();
            s.node.foot_target_frame = frame.into();
            let e = Core::new(s, "leg_dh").err().expect(frame).to_string();
            assert!(
                e.starts_with("foot_target_frame:") && e.contains(frame),
                "{e}"
            );
        }
        // The root, and the tracker's frame.
        for (prefix, frame) in [
            ("", "pelvis"),
            ("r_", "pelvis"),
            ("", "world"),
            ("r_", "world"),
        ] {
            let mut s = settings(0.02);
            s.node.frame_prefix = prefix.into();
            s.node.foot_target_frame = frame.into();
            assert!(Core::new(s, "leg_dh").is_ok(), "{prefix}{frame}");
        }
    }

    #[test]
    fn nothing_panics_on_hostile_input() {
        let mut c = core(0.02);
        let now = Instant::now();
        for v in [f64::NAN, f64::INFINITY, -1e308, 1e308, 0.0] {
            let q = [v, v, v, v];
            for b in Body::ALL {
                c.on_pose(b, &pose(i64::MAX, "", [v, v, v], q), now);
                c.on_pose(b, &pose(i64::MIN, "", [v, v, v], ID), now);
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
