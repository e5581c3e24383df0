//! The node's handlers: one method per kind of event ([`Io::on_command`], [`Io::on_pose`],
//! [`Io::on_parameter_request`], [`Io::on_apply_calibration`], [`Io::on_tick`]). Each
//! hands the message to the pure modules ([`Core`], [`ParamGate`], [`Reporter`]), which
//! decide, and does what they say with DDS: publish, reply, log.

use std::pin::Pin;
use std::time::{Duration, Instant};

use ros2_client::parameters::raw as rcl_raw;
use ros2_client::rcl_interfaces as rcl;
use ros2_client::ros2::ReadError;
use ros2_client::{rosout, Node, RmwRequestId};

use super::core::Core;
use super::dds_watch::{self, DdsWatch};
use super::diagnostics;
use super::endpoints::{dds_lost, Names, Outputs, Services};
use super::error::NodeError;
use super::messages::{JointState, LegJointAngles, PoseStamped};
use super::param_gate::{parameter_event, Accepted, ParamGate};
use super::publish::{log_change, logged, send};
use super::throttle::{Report, Reporter};
use crate::measure::Body;
use crate::params::Settings;

/// A command as it came off its topic.
pub enum Command {
    /// `desired_joint_angles`.
    Angles(Result<LegJointAngles, ReadError>),
    /// `desired_joint_states`.
    States(Result<JointState, ReadError>),
}

/// A request to one of the parameter services.
pub enum ParamRequest {
    /// `~/get_parameters`.
    Get(RmwRequestId, rcl::GetParametersRequest),
    /// `~/get_parameter_types`.
    Types(RmwRequestId, rcl::GetParameterTypesRequest),
    /// `~/list_parameters`.
    List(RmwRequestId, rcl::ListParametersRequest),
    /// `~/describe_parameters`.
    Describe(RmwRequestId, rcl::DescribeParametersRequest),
    /// `~/set_parameters`: each parameter judged as its own request.
    Set(RmwRequestId, rcl::SetParametersRequest),
    /// `~/set_parameters_atomically`: all or nothing.
    Atomic(RmwRequestId, rcl::SetParametersRequest),
}

/// The node's timers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tick {
    /// A body is due to go stale.
    Staleness,
    /// The periodic /diagnostics.
    Diagnostics,
    /// The DDS threads' census.
    Dds,
    /// The learned estimate, once a second.
    Learn,
}

/// The timers' state. Staleness is checked after every pose and, without poses, when the
/// core says a body will go stale (no polling: a running tracker costs no timer
/// wake-ups).
pub struct Timers {
    /// Fires when the core says a body will go stale ([`Tick::Staleness`]).
    pub staleness: Pin<Box<tokio::time::Sleep>>,
    /// Every `diagnostics_period` ([`Tick::Diagnostics`]).
    pub diagnostics: tokio::time::Interval,
    /// The DDS threads' census ([`Tick::Dds`]).
    pub dds: tokio::time::Interval,
    /// Once a second ([`Tick::Learn`]).
    pub learn: tokio::time::Interval,
}

/// The schema bounds the period to [0.01, 60] s.
fn period(s: &Settings) -> Duration {
    Duration::from_secs_f64(s.node.diagnostics_period)
}

fn far() -> tokio::time::Instant {
    tokio::time::Instant::now() + Duration::from_secs(3600)
}

impl Timers {
    fn new(s: &Settings) -> Self {
        Self {
            staleness: Box::pin(tokio::time::sleep_until(far())),
            diagnostics: tokio::time::interval(period(s)),
            dds: tokio::time::interval(dds_watch::PERIOD),
            learn: tokio::time::interval(Duration::from_secs(1)),
        }
    }
}

/// A subscribed input, for the messages on it that do not decode.
#[derive(Debug, Clone, Copy)]
enum Input {
    /// An index into [`diagnostics::COMMAND_TOPICS`].
    Command(usize),
    Pose(Body),
}

impl Input {
    /// The throttle key of its malformed messages.
    fn key(self) -> &'static str {
        match self {
            Input::Command(0) => "malformed desired_joint_angles",
            Input::Command(_) => "malformed desired_joint_states",
            Input::Pose(Body::Pelvis) => "malformed pelvis",
            Input::Pose(Body::Femur) => "malformed femur",
            Input::Pose(Body::Tibia) => "malformed tibia",
        }
    }
}

/// What RustDDS says of a sample it could not decode, without the topic and type it
/// appends (the log line names the topic already). `None`: not a bad message but a
/// middleware failure.
fn malformed_reason(e: &ReadError) -> Option<String> {
    match e {
        ReadError::Deserialization { reason } => {
            let cut = reason
                .find("Topic =")
                .map_or(reason.as_str(), |i| &reason[..i]);
            Some(cut.trim_end_matches([' ', ',']).to_owned())
        }
        ReadError::Malformed => Some("malformed sample metadata".to_owned()),
        _ => None,
    }
}

fn logged_response(what: &str, r: Result<(), ros2_client::WriteError<()>>) {
    if let Err(e) = r {
        tracing::warn!("{what} response not sent: {e:?}");
    }
}

/// The node at run time: its DDS node and outputs, the core and the parameter gate.
pub struct Io {
    /// The ros2-client node.
    pub node: Node,
    /// Every rule, without DDS.
    pub core: Core,
    /// The node's publishers.
    pub out: Outputs,
    /// The node's timers.
    pub timers: Timers,
    gate: ParamGate,
    reporter: Reporter,
    names: Names,
    dds_watch: DdsWatch,
}

impl Io {
    /// The handlers of a node whose endpoints are up.
    pub fn new(
        node: Node,
        core: Core,
        out: Outputs,
        gate: ParamGate,
        names: Names,
        dds_watch: DdsWatch,
    ) -> Self {
        let s = core.settings();
        Self {
            timers: Timers::new(s),
            reporter: Reporter::new(period(s)),
            node,
            core,
            out,
            gate,
            names,
            dds_watch,
        }
    }

    /// What the node publishes once it is up: the model and the first /diagnostics.
    pub fn start(&mut self) {
        self.out.description(self.core.urdf().to_owned());
        self.out.static_tf(self.core.static_tf());
        self.out.diagnostics(self.core.diagnostics(Instant::now()));
    }

    /// A log line and its /rosout line, and the immediate /diagnostics, as `report` says.
    fn report(&self, report: Report) {
        if let Some(line) = report.line {
            tracing::warn!("{line}");
            rosout!(self.node, ros2_client::ros2::LogLevel::Warn, "{}", line);
        }
        if report.diagnostics {
            self.out.diagnostics(self.core.diagnostics(Instant::now()));
        }
    }

    fn warn(&mut self, key: &'static str, line: &str) {
        let line = self.reporter.line(key, line, Instant::now());
        self.report(Report {
            line,
            diagnostics: false,
        });
    }

    /// A command: its foot target published, or why there is none reported.
    pub fn on_command(&mut self, command: Command) {
        let now = Instant::now();
        let (source, r) = match command {
            Command::Angles(Ok(msg)) => ("desired_joint_angles", self.core.on_angles(&msg, now)),
            Command::States(Ok(msg)) => {
                ("desired_joint_states", self.core.on_joint_state(&msg, now))
            }
            Command::Angles(Err(e)) => return self.on_read_error(Input::Command(0), &e),
            Command::States(Err(e)) => return self.on_read_error(Input::Command(1), &e),
        };
        match r {
            Ok(target) => self.on_target(target),
            Err(e) => {
                let report =
                    self.reporter
                        .event(e.field(), &format!("{source} rejected: {e}"), now);
                self.report(report);
            }
        }
    }

    fn on_target(&mut self, target: PoseStamped) {
        let r = self.out.foot_target.send(&self.node, target);
        let outcome = self.core.target_outcome(r.is_ok(), Instant::now());
        log_change(
            Some(&self.node),
            "foot_target",
            outcome.change,
            r.err().as_deref(),
        );
        if let Some(resets) = outcome.reset {
            let after = self.core.settings().node.target_writer_reset_after;
            self.out.foot_target.replace(&mut self.node, resets, after);
        }
        if outcome.change.changed() || outcome.reset.is_some() {
            self.out.diagnostics(self.core.diagnostics(Instant::now()));
        }
    }

    /// A tracked pose: the measurement outputs of every sample it completes, its tracking
    /// faults reported, and the staleness timer set again.
    pub fn on_pose(&mut self, body: Body, r: Result<PoseStamped, ReadError>) {
        let msg = match r {
            Ok(msg) => msg,
            Err(e) => return self.on_read_error(Input::Pose(body), &e),
        };
        let outputs = self.core.on_pose(body, &msg, Instant::now());
        let (node, out, stats) = (&self.node, &self.out, &mut self.core.state.outputs);
        let mut changed = false;
        if let Some(tf) = outputs.pelvis_tf {
            changed |= logged(Some(node), &mut stats.tf, "tf", send(&out.tf, tf));
        }
        for (error, joints, tf) in outputs.samples {
            if let Some(tf) = tf {
                changed |= logged(Some(node), &mut stats.tf, "tf", send(&out.tf, tf));
            }
            let r = send(&out.model_error, error);
            changed |= logged(Some(node), &mut stats.model_error, "model_error", r);
            let r = send(&out.joint_states, joints);
            changed |= logged(Some(node), &mut stats.joint_states, "joint_states", r);
        }
        if changed {
            self.out.diagnostics(self.core.diagnostics(Instant::now()));
        }
        let mut publish = false;
        for (kind, what) in self.core.tracking_faults() {
            let report = self
                .reporter
                .event(kind, &format!("tracking: {what}"), Instant::now());
            publish |= report.diagnostics;
            self.report(Report {
                diagnostics: false,
                ..report
            });
        }
        if publish {
            self.out.diagnostics(self.core.diagnostics(Instant::now()));
        }
        self.check_staleness();
    }

    /// A sample on `input`'s subscription that did not decode: counted per topic in the
    /// status of its input, logged once per topic and second, and one immediate
    /// /diagnostics per topic and period. The stream goes on with the next sample
    /// (RustDDS moves its read position past a sample that fails to decode).
    fn on_read_error(&mut self, input: Input, e: &ReadError) {
        let n = &self.names;
        let topic = match input {
            Input::Command(0) => &n.angles,
            Input::Command(_) => &n.states,
            Input::Pose(b) => [&n.pelvis, &n.femur, &n.tibia][b as usize],
        }
        .clone();
        let Some(why) = malformed_reason(e) else {
            return self.warn("read error", &format!("{topic}: {e}"));
        };
        let now = Instant::now();
        match input {
            Input::Command(i) => self.core.malformed_command(i, &why),
            Input::Pose(body) => self.core.malformed_pose(body, &why, now),
        }
        let line = format!("{topic}: malformed message dropped: {why} (counted on /diagnostics)");
        let report = self.reporter.event(input.key(), &line, now);
        self.report(report);
    }

    /// Staleness now, reported if it changed, and the timer set for the next change.
    fn check_staleness(&mut self) {
        let now = Instant::now();
        if let Some(stale) = self.core.tick(now) {
            if stale {
                tracing::warn!("tracking stale");
                rosout!(
                    self.node,
                    ros2_client::ros2::LogLevel::Warn,
                    "tracking stale: no pose within tracking_timeout"
                );
            } else {
                tracing::info!("tracking fresh");
            }
            self.out.diagnostics(self.core.diagnostics(now));
        }
        let now = Instant::now();
        let due = match self.core.next_tick(now) {
            Some(due) => tokio::time::Instant::now() + due.saturating_duration_since(now),
            None => far(),
        };
        self.timers.staleness.as_mut().reset(due);
    }

    /// A timer. `Err` only when the DDS threads have gone: the node must end.
    pub fn on_tick(&mut self, tick: Tick) -> Result<(), NodeError> {
        match tick {
            Tick::Staleness => self.check_staleness(),
            Tick::Diagnostics => self.out.diagnostics(self.core.diagnostics(Instant::now())),
            Tick::Dds => {
                if let Err(why) = self.dds_watch.check() {
                    let name = self.core.name();
                    let status = diagnostics::dds_lost_status(name, &why);
                    dds_lost(&self.node, &self.out, status, &why);
                    return Err(NodeError::DdsLost(why));
                }
            }
            Tick::Learn => {
                if let Some(msg) = self.core.learn_tick() {
                    if let Err(why) = send(&self.out.knee_calibration, msg) {
                        tracing::warn!("knee_calibration not sent: {why}");
                    }
                }
            }
        }
        Ok(())
    }

    /// A refused parameter, logged (throttled) with its reason.
    fn warn_refused(&mut self, result: &rcl_raw::SetParametersResult) {
        if !result.successful {
            let line = format!("parameter set refused: {}", result.reason);
            self.warn("parameter set refused", &line);
        }
    }

    /// A parameter service request, answered; an accepted set is applied.
    pub async fn on_parameter_request(&mut self, services: &Services, request: ParamRequest) {
        let g = &mut self.gate;
        let accepted = match request {
            ParamRequest::Get(id, req) => {
                let values = g.get(&req.names);
                let r = rcl::GetParametersResponse { values };
                logged_response(
                    "get_parameters",
                    services.get.async_send_response(id, r).await,
                );
                None
            }
            ParamRequest::Types(id, req) => {
                let r = rcl::GetParameterTypesResponse {
                    values: g.types(&req.names),
                };
                let sent = services.types.async_send_response(id, r).await;
                logged_response("get_parameter_types", sent);
                None
            }
            ParamRequest::List(id, req) => {
                let r = rcl::ListParametersResponse {
                    result: g.list(&req.prefixes, req.depth),
                };
                logged_response(
                    "list_parameters",
                    services.list.async_send_response(id, r).await,
                );
                None
            }
            ParamRequest::Describe(id, req) => {
                let r = rcl::DescribeParametersResponse {
                    values: g.describe(&req.names),
                };
                let sent = services.describe.async_send_response(id, r).await;
                logged_response("describe_parameters", sent);
                None
            }
            ParamRequest::Set(id, req) => {
                let (results, accepted) = g.set(req.parameter);
                for r in &results {
                    self.warn_refused(r);
                }
                let r = rcl::SetParametersResponse { results };
                logged_response(
                    "set_parameters",
                    services.set.async_send_response(id, r).await,
                );
                accepted
            }
            ParamRequest::Atomic(id, req) => {
                let (result, accepted) = g.set_atomically(req.parameter);
                self.warn_refused(&result);
                let r = rcl::SetParametersAtomicallyResponse { result };
                let sent = services.atomic.async_send_response(id, r).await;
                logged_response("set_parameters_atomically", sent);
                accepted
            }
        };
        if let Some(accepted) = accepted {
            self.apply(accepted);
        }
    }

    /// `~/apply_calibration`: the learned estimate through the gate, answered.
    pub async fn on_apply_calibration(&mut self, services: &Services, id: RmwRequestId) {
        let (response, accepted) = self.gate.apply_calibration(self.core.calibration_request());
        if response.success {
            tracing::info!("apply_calibration: {}", response.message);
        } else {
            let line = format!("apply_calibration refused: {}", response.message);
            self.warn("apply_calibration refused", &line);
        }
        let sent = services
            .apply_calibration
            .async_send_response(id, response)
            .await;
        logged_response("apply_calibration", sent);
        if let Some(accepted) = accepted {
            self.apply(accepted);
        }
    }

    /// An accepted parameter set: announced on /parameter_events, swapped into the core,
    /// and the outputs and timers that depend on it refreshed.
    fn apply(&mut self, accepted: Accepted) {
        for (name, value) in &accepted.changed {
            tracing::info!("parameter {name} set to {value}");
        }
        let event = parameter_event(
            self.node.time_now().into(),
            self.node.fully_qualified_name(),
            &accepted,
        );
        if let Err(e) = self.out.parameter_events.publish(event) {
            tracing::warn!("parameter event not published: {e:?}");
        }
        let old_period = period(self.core.settings());
        self.core.apply(accepted);
        self.out.description(self.core.urdf().to_owned());
        self.out.static_tf(self.core.static_tf());
        let new_period = period(self.core.settings());
        if new_period != old_period {
            self.timers.diagnostics = tokio::time::interval(new_period);
            self.reporter.set_period(new_period);
        }
        // tracking_timeout may have changed.
        self.check_staleness();
    }
}
