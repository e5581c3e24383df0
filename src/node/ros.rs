//! The ros2-client glue: endpoints with explicit QoS, the spinner (discovery and the
//! parameter services), the event loop and shutdown. No decisions are made here; they
//! are all in [`Core`].

use std::cell::RefCell;
use std::pin::pin;
use std::time::{Duration, Instant};

use futures::StreamExt;
use ros2_client::dds::rustdds::Topic;
use ros2_client::qos::{Durability, History, Liveliness, QosProfile, Reliability, WhenFull};
use ros2_client::rcl_interfaces as rcl;
use ros2_client::{
    rosout, Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, Server,
    ServiceMapping, ServiceTypeName, WriteError,
};
use serde::Serialize;

use super::args::RosArgs;
use super::core::Core;
use super::dds_watch::{self, DdsWatch};
use super::diagnostics::{self, SendStats};
use super::messages::{
    DiagnosticArray, JointState, KneeCalibration, LegJointAngles, ModelError, PoseStamped,
    RosMessage, StringMsg, TFMessage, Time, TriggerRequest, TriggerResponse,
};
use super::param_gate::{to_raw, Accepted, ParamGate};
use super::throttle::Throttle;
use crate::measure::Body;
use crate::params::{self, NodeId, ParamError, Params, Settings};

/// Depth of the command subscriptions and the foot-target publisher: a burst of 1,000
/// commands is answered in full (the burst benchmark), at no cost when quiet.
pub const COMMAND_DEPTH: usize = 1000;
/// Depth of tracking subscriptions (best-effort) and of the measurement outputs: 100 ms
/// of a 1 kHz tracker.
pub const TRACKING_DEPTH: usize = 100;
/// Depth of the other outputs (diagnostics).
pub const OUTPUT_DEPTH: usize = 10;

#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error(transparent)]
    Args(#[from] super::args::ArgsError),
    #[error(transparent)]
    Params(#[from] ParamError),
    #[error("topics collide: {0}")]
    Collision(String),
    #[error(transparent)]
    ParamsFile(#[from] crate::params::ConfigError),
    #[error("ROS_DOMAIN_ID '{0}' is not a domain id (0..=232)")]
    DomainId(String),
    #[error("ROS 2: {0}")]
    Ros(String),
    #[error(transparent)]
    Build(#[from] super::model::BuildError),
    #[error("{0}")]
    DdsLost(String),
    #[error("another node named {name} is running (DDS participant {participant}): two nodes of one name would each turn a command into a target and each apply a parameter set; stop it or give this one another name or namespace (-r __node:=NAME, -r __ns:=/NS)")]
    Duplicate { name: String, participant: String },
}

fn ros<E: std::fmt::Debug>(what: &str) -> impl FnOnce(E) -> NodeError + '_ {
    move |e| NodeError::Ros(format!("{what}: {e:?}"))
}

/// A participant that discovers by SPDP multicast but neither joins nor advertises the
/// user-traffic multicast group: peers send it user data by unicast, and samples
/// multicast to other participants' readers do not wake its event loop.
fn new_context(domain: u16) -> ros2_client::CreateResult<Context> {
    let participant = ros2_client::dds::rustdds::DomainParticipantBuilder::new(domain)
        .user_traffic_multicast(false)
        .build()?;
    Context::from_domain_participant(participant)
}

/// `when_full` only matters to publishers: what `publish` does while a matched reliable
/// subscriber has left RustDDS's whole send window (8,192 samples) unacknowledged.
fn qos(reliable: bool, transient_local: bool, depth: usize, when_full: WhenFull) -> QosProfile {
    QosProfile::publisher_default()
        .reliability(if reliable {
            Reliability::Reliable { when_full }
        } else {
            Reliability::BestEffort
        })
        .durability(if transient_local {
            Durability::TransientLocal
        } else {
            Durability::Volatile
        })
        .history(History::KeepLast { depth })
}

fn type_name<T: RosMessage>() -> MessageTypeName {
    let pkg = T::TYPE_NAME.split('/').next().unwrap_or_default();
    let name = T::TYPE_NAME.rsplit('/').next().unwrap_or_default();
    MessageTypeName::new(pkg, name)
}

fn domain_id() -> Result<u16, NodeError> {
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(v) if v.trim().is_empty() => Ok(0),
        Ok(v) => v
            .trim()
            .parse::<u16>()
            .ok()
            .filter(|d| *d <= 232)
            .ok_or(NodeError::DomainId(v)),
        Err(_) => Ok(0),
    }
}

/// Topics every ROS 2 node shares whatever its parameters say: ours may not land on one.
const IMPLICIT_TOPICS: [(&str, &str); 3] = [
    ("every node's log (rcl_interfaces/msg/Log)", "/rosout"),
    (
        "every node's parameter changes (rcl_interfaces/msg/ParameterEvent)",
        "/parameter_events",
    ),
    ("the ROS 2 graph's node list", "/ros_discovery_info"),
];

/// Every endpoint's name, resolved in the node's namespace and remapped.
#[derive(Debug, Clone)]
struct Names {
    angles: String,
    states: String,
    pelvis: String,
    femur: String,
    tibia: String,
    foot_target: String,
    model_error: String,
    joint_states: String,
    robot_description: String,
    diagnostics: String,
    tf: String,
    tf_static: String,
    knee_calibration: String,
}

impl Names {
    /// Resolves and checks that no two endpoints share a name: an output on an input
    /// would feed the node its own messages, and two outputs on one topic would mix
    /// types or meanings.
    fn new(args: &RosArgs, id: &NodeId, s: &Settings) -> Result<Self, NodeError> {
        let t = &s.node.topics;
        let c = &s.config.tracking;
        let r = |n: &str| args.resolve(id, n);
        let names = Names {
            angles: r(&t.desired_joint_angles),
            states: r(&t.desired_joint_states),
            pelvis: r(&c.pelvis_topic),
            femur: r(&c.femur_topic),
            tibia: r(&c.tibia_topic),
            foot_target: r(&t.foot_target),
            model_error: r(&t.model_error),
            joint_states: r(&t.joint_states),
            robot_description: r(&t.robot_description),
            diagnostics: r(&t.diagnostics),
            tf: r(&t.tf),
            tf_static: r(&t.tf_static),
            knee_calibration: r(&t.knee_calibration),
        };
        let all = [
            ("topics.desired_joint_angles", &names.angles),
            ("topics.desired_joint_states", &names.states),
            ("tracking.pelvis_topic", &names.pelvis),
            ("tracking.femur_topic", &names.femur),
            ("tracking.tibia_topic", &names.tibia),
            ("topics.foot_target", &names.foot_target),
            ("topics.model_error", &names.model_error),
            ("topics.joint_states", &names.joint_states),
            ("topics.robot_description", &names.robot_description),
            ("topics.diagnostics", &names.diagnostics),
            ("topics.tf", &names.tf),
            ("topics.tf_static", &names.tf_static),
            ("topics.knee_calibration", &names.knee_calibration),
        ];
        for (i, (k1, n1)) in all.iter().enumerate() {
            if let Some((what, _)) = IMPLICIT_TOPICS.iter().find(|(_, n2)| n2 == n1) {
                return Err(NodeError::Collision(format!(
                    "{k1} resolves to {n1}, which carries {what}; every input and output needs its own topic"
                )));
            }
            if let Some((k2, _)) = all[..i].iter().find(|(_, n2)| n2 == n1) {
                return Err(NodeError::Collision(format!(
                    "{k2} and {k1} both resolve to {n1}; every input and output needs its own topic"
                )));
            }
            Name::parse(n1).map_err(|e| NodeError::Ros(format!("{k1} '{n1}': {e:?}")))?;
        }
        Ok(names)
    }
}

/// Runs `leg_dh node ARGS...` until SIGINT or SIGTERM.
pub fn run(args: &[String]) -> Result<(), NodeError> {
    let ros_args = RosArgs::parse(args)?;
    let id = ros_args.node_id()?;
    let mut texts = Vec::new();
    for path in &ros_args.params_files {
        // Size- and depth-bounded like every other params file the program reads.
        texts.push(crate::params::read_params_file(path)?);
    }
    let (params, settings) = params::load(&texts, &ros_args.params, &id)?;
    let names = Names::new(&ros_args, &id, &settings)?;
    // One thread: the event loop and the spinner share it, so a message costs one wake-up
    // of this thread (from RustDDS's own) rather than a hand-off between runtime threads.
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| NodeError::Ros(format!("tokio runtime: {e}")))?;
    runtime.block_on(run_async(id, names, params, settings))
}

struct Outputs {
    foot_target: TargetWriter,
    model_error: Publisher<ModelError>,
    joint_states: Publisher<JointState>,
    robot_description: Publisher<StringMsg>,
    diagnostics: Publisher<DiagnosticArray>,
    tf: Publisher<TFMessage>,
    tf_static: Publisher<TFMessage>,
    knee_calibration: Publisher<KneeCalibration>,
    /// Diagnostics cannot report their own failures; they are only logged.
    diagnostics_sends: RefCell<SendStats>,
}

impl Outputs {
    fn diagnostics(&self, array: DiagnosticArray) {
        let r = send(&self.diagnostics, array);
        logged(
            None,
            &mut self.diagnostics_sends.borrow_mut(),
            "/diagnostics",
            r,
        );
    }

    fn static_tf(&self, tf: Option<TFMessage>) {
        if let Some(tf) = tf {
            if let Err(why) = send(&self.tf_static, tf) {
                tracing::warn!("/tf_static not sent: {why}");
            }
        }
    }

    fn description(&self, urdf: String) {
        if let Err(why) = send(&self.robot_description, StringMsg { data: urdf }) {
            tracing::warn!("/robot_description not sent: {why}");
        }
    }
}

/// Publishes; `Err(why)` when DDS refused the sample (it is then dropped).
fn send<M: Serialize>(p: &Publisher<M>, m: M) -> Result<(), String> {
    p.publish(m).map_err(|e| match e {
        WriteError::WouldBlock { .. } => {
            "send window full: a reliable subscriber is not acknowledging".to_owned()
        }
        e => e.to_string(),
    })
}

/// Counts the outcome and logs where a run of refused samples starts and ends (one line
/// each, however long the run; the start on /rosout too). `true`: the output's state
/// changed. `/diagnostics` itself logs to the node's log only (`node` None).
fn logged(node: Option<&Node>, stats: &mut SendStats, topic: &str, r: Result<(), String>) -> bool {
    let now = Instant::now();
    match r {
        Ok(()) => match stats.sent() {
            Some(n) => {
                tracing::info!("{topic} sending again after {n} not sent");
                true
            }
            None => false,
        },
        Err(why) => {
            let first = stats.not_sent(now);
            if first {
                tracing::warn!(
                    "{topic} not sent: {why} (counted on /diagnostics until it recovers)"
                );
                if let Some(node) = node {
                    rosout!(
                        *node,
                        ros2_client::ros2::LogLevel::Warn,
                        "{} not sent: {}",
                        topic,
                        why
                    );
                }
            }
            first
        }
    }
}

/// The foot-target writer.
///
/// A Fast DDS reader that loses datagrams in a flood can wedge on a writer's repairs, and
/// stays wedged for every later writer of the topic while that writer is matched
/// (tests/harness/test_node_flood_wedge.py). A writer whose send window stays full is
/// therefore deleted and replaced: its SEDP dispose (which carries `PID_KEY_HASH`, see
/// vendor/rustdds/PATCHES.md) unmatches it at the reader.
struct TargetWriter {
    publisher: Publisher<PoseStamped>,
    /// A replacement writer: targets wait until a subscriber has matched it, since a
    /// sample written before that reaches nobody yet would become the step limit's
    /// reference.
    awaiting_match: bool,
}

impl TargetWriter {
    fn new(node: &mut Node, topic: &Topic, qos: &QosProfile) -> Result<Self, NodeError> {
        let publisher = node
            .create_publisher(topic, Some(qos.clone()))
            .map_err(ros("foot-target publisher"))?;
        Ok(Self {
            publisher,
            awaiting_match: false,
        })
    }

    fn send(&mut self, node: &Node, target: PoseStamped) -> Result<(), String> {
        if self.awaiting_match {
            if self.publisher.get_subscription_count(node) == 0 {
                return Err("no subscriber has matched the new writer yet".to_owned());
            }
            self.awaiting_match = false;
        }
        send(&self.publisher, target)
    }
}

/// A new foot-target writer in place of one whose send window stayed full for `after`.
/// Whatever the old one still held unacknowledged is given up, as a keep-last writer
/// would.
fn replace_target_writer(
    node: &mut Node,
    out: &mut Outputs,
    (topic, qos): (&Topic, &QosProfile),
    resets: u64,
    after: Duration,
) {
    match TargetWriter::new(node, topic, qos) {
        Ok(mut w) => {
            w.awaiting_match = true;
            drop(std::mem::replace(&mut out.foot_target, w));
            let why = format!(
                "foot_target: send window full for {:.1} s (a subscriber acknowledges nothing); \
                 replaced the writer ({resets} so far)",
                after.as_secs_f64()
            );
            tracing::warn!("{why}");
            rosout!(*node, ros2_client::ros2::LogLevel::Warn, "{}", why);
        }
        Err(e) => tracing::error!("foot_target: the writer could not be replaced: {e}"),
    }
}

/// Says, wherever it still can, that the DDS threads have stopped, and makes sure the
/// process ends soon whatever shutdown then does with a half-dead participant.
fn dds_lost(node: &Node, out: &Outputs, name: &str, why: &str) {
    tracing::error!("{why}");
    rosout!(*node, ros2_client::ros2::LogLevel::Error, "{}", why);
    out.diagnostics(diagnostics::array(
        Time::now(),
        vec![diagnostics::dds_lost_status(name, why)],
    ));
    // Within the second a supervisor is promised, even if dropping the participant hangs.
    std::thread::spawn(|| {
        std::thread::sleep(Duration::from_millis(500));
        std::process::exit(1); // what the binary returns for any error
    });
}

/// The six rcl_interfaces parameter services, served by the node itself (see
/// [`ParamGate`]).
struct ParamServers {
    get: Server<rcl::GetParametersRequest, rcl::GetParametersResponse>,
    types: Server<rcl::GetParameterTypesRequest, rcl::GetParameterTypesResponse>,
    set: Server<rcl::SetParametersRequest, rcl::SetParametersResponse>,
    atomic: Server<rcl::SetParametersRequest, rcl::SetParametersAtomicallyResponse>,
    list: Server<rcl::ListParametersRequest, rcl::ListParametersResponse>,
    describe: Server<rcl::DescribeParametersRequest, rcl::DescribeParametersResponse>,
}

impl ParamServers {
    fn new(node: &mut Node) -> Result<Self, NodeError> {
        let fq = node.fully_qualified_name();
        // Reliable, keep-last 10: a client's burst of requests is answered in full.
        let q = QosProfile::publisher_default().history(History::KeepLast { depth: 10 });
        macro_rules! server {
            ($name:expr, $ty:expr) => {
                node.create_server(
                    ServiceMapping::Enhanced,
                    &Name::new(&fq, $name).map_err(ros("service name"))?,
                    &ServiceTypeName::new("rcl_interfaces", $ty),
                    q.clone(),
                    q.clone(),
                )
                .map_err(ros("parameter service"))?
            };
        }
        Ok(Self {
            get: server!("get_parameters", "GetParameters"),
            types: server!("get_parameter_types", "GetParameterTypes"),
            set: server!("set_parameters", "SetParameters"),
            atomic: server!("set_parameters_atomically", "SetParametersAtomically"),
            list: server!("list_parameters", "ListParameters"),
            describe: server!("describe_parameters", "DescribeParameters"),
        })
    }
}

fn logged_response(what: &str, r: Result<(), ros2_client::WriteError<()>>) {
    if let Err(e) = r {
        tracing::warn!("{what} response not sent: {e:?}");
    }
}

/// One log line and /rosout line per `key` and second, with the count held back since.
fn throttled_warn(node: &Node, throttle: &mut Throttle, key: &'static str, line: &str) {
    if let Some(held) = throttle.report(key, Instant::now()) {
        let more = if held > 0 {
            format!(" ({held} more like it suppressed in the last second)")
        } else {
            String::new()
        };
        tracing::warn!("{line}{more}");
        rosout!(*node, ros2_client::ros2::LogLevel::Warn, "{}{}", line, more);
    }
}

/// A subscribed input, for the messages on it that do not decode.
#[derive(Debug, Clone, Copy)]
enum Input {
    /// An index into [`super::diagnostics::COMMAND_TOPICS`].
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
fn malformed_reason(e: &ros2_client::ros2::ReadError) -> Option<String> {
    use ros2_client::ros2::ReadError;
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

/// The throttles of the event loop: log lines (per key and second) and immediate
/// /diagnostics (per key and diagnostics period; the periodic one carries the rest).
struct Throttles {
    log: Throttle,
    diag: Throttle,
}

/// A sample on `input`'s subscription that did not decode: counted per topic in the
/// status of its input, logged once per topic and second, and one immediate
/// /diagnostics per topic and period. The stream goes on with the next sample (RustDDS
/// moves its read position past a sample that fails to decode).
fn on_read_error(
    node: &Node,
    out: &Outputs,
    core: &mut Core,
    t: &mut Throttles,
    input: Input,
    topic: &str,
    e: &ros2_client::ros2::ReadError,
) {
    let Some(why) = malformed_reason(e) else {
        throttled_warn(node, &mut t.log, "read error", &format!("{topic}: {e}"));
        return;
    };
    let now = Instant::now();
    match input {
        Input::Command(i) => core.malformed_command(i, &why),
        Input::Pose(body) => core.malformed_pose(body, &why, now),
    }
    let key = input.key();
    throttled_warn(
        node,
        &mut t.log,
        key,
        &format!("{topic}: malformed message dropped: {why} (counted on /diagnostics)"),
    );
    if t.diag.report(key, now).is_some() {
        out.diagnostics(core.diagnostics(now));
    }
}

/// A refused command: logged once per field and second, one immediate /diagnostics per
/// field and period.
fn on_rejected(
    node: &Node,
    out: &Outputs,
    core: &mut Core,
    t: &mut Throttles,
    source: &str,
    e: &super::commands::Rejection,
) {
    throttled_warn(
        node,
        &mut t.log,
        e.field(),
        &format!("{source} rejected: {e}"),
    );
    if t.diag.report(e.field(), Instant::now()).is_some() {
        out.diagnostics(core.diagnostics(Instant::now()));
    }
}

/// The tracking faults of the last pose: logged once per kind and second, one immediate
/// /diagnostics per kind and period.
fn log_tracking_faults(node: &Node, out: &Outputs, core: &mut Core, t: &mut Throttles) {
    let mut publish = false;
    for (kind, what) in core.tracking_faults() {
        throttled_warn(node, &mut t.log, kind, &format!("tracking: {what}"));
        publish |= t.diag.report(kind, Instant::now()).is_some();
    }
    if publish {
        out.diagnostics(core.diagnostics(Instant::now()));
    }
}

/// A participant that announces a node named `fqn` within `wait` of discovery, other
/// than `own`: the ROS graph's `ros_discovery_info`, read transient-local so a node that
/// announced itself before this one started is heard too.
async fn another_node_named(
    node: &mut Node,
    context: &Context,
    fqn: &str,
    own: &[ros2_client::gid::Gid],
    wait: Duration,
) -> Result<Option<String>, NodeError> {
    use ros2_client::entities_info::ParticipantEntitiesInfo;
    let q = QosProfile::publisher_default()
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 100 });
    let topic = context
        .create_topic(
            ros2_client::builtin_topics::ros_discovery::TOPIC_NAME.to_owned(),
            MessageTypeName::new("rmw_dds_common", "ParticipantEntitiesInfo"),
            &q,
        )
        .map_err(ros("ros_discovery_info topic"))?;
    let sub = node
        .create_subscription::<ParticipantEntitiesInfo>(&topic, Some(q))
        .map_err(ros("ros_discovery_info subscription"))?;
    let deadline = tokio::time::Instant::now() + wait;
    let mut stream = pin!(sub.async_stream());
    loop {
        match tokio::time::timeout_at(deadline, stream.next()).await {
            Err(_) | Ok(None) => return Ok(None),
            Ok(Some(Ok((info, _)))) => {
                if !own.contains(&info.gid())
                    && info.nodes().iter().any(|n| n.fully_qualified_name() == fqn)
                {
                    return Ok(Some(format!("{:?}", info.gid())));
                }
            }
            Ok(Some(Err(e))) => tracing::debug!("ros_discovery_info: {e:?}"),
        }
    }
}

async fn run_async(
    id: NodeId,
    names: Names,
    params: Params,
    settings: Settings,
) -> Result<(), NodeError> {
    let domain = domain_id()?;
    let context = new_context(domain).map_err(ros("creating the DDS participant"))?;
    // The participant's event and discovery loops, as they are now (see `dds_watch`).
    let dds_watch = DdsWatch::new().map_err(|e| NodeError::Ros(format!("DDS threads: {e}")))?;
    tracing::debug!("watching the DDS threads {dds_watch:?}");
    let node_name = NodeName::new(&id.namespace, &id.name).map_err(ros("node name"))?;
    // ros2-client's parameter services are off: this node serves them from its gate, and
    // announces each accepted request as one ParameterEvent, as rcl does (ros2-client's
    // `Node::set_parameter` would announce the names of one atomic request one by one).
    let options = NodeOptions::new()
        .enable_rosout(true)
        .start_parameter_services(false);
    let mut node: Node = context
        .new_node(node_name, options)
        .map_err(ros("creating the node"))?;
    let parameter_events: Publisher<ros2_client::parameters::raw::ParameterEvent> = node
        .create_publisher(&context.get_parameter_events_topic(), None)
        .map_err(ros("parameter events publisher"))?;
    let mut gate = ParamGate::new(params);

    let mut core = Core::new(settings, &id.name)?;
    let n = &names;
    macro_rules! topic {
        ($ty:ty, $name:expr, $qos:expr) => {{
            let name = Name::parse($name).map_err(ros("topic name"))?;
            node.create_topic(&name, type_name::<$ty>(), &$qos)
                .map_err(ros("creating a topic"))?
        }};
    }
    // Outputs never wait for send-window space: the node has one thread, and a subscriber
    // that stops acknowledging (a hung controller) must not hold up command checks, the
    // other outputs or the staleness check; the sample is dropped and counted instead.
    // The description is published only at start and on a parameter change, and dropping
    // it would leave an outdated model latched, so it may wait (100 ms at most).
    let command_qos = qos(true, false, COMMAND_DEPTH, WhenFull::Fail);
    let tracking_qos = qos(false, false, TRACKING_DEPTH, WhenFull::Fail);
    let measure_qos = qos(true, false, TRACKING_DEPTH, WhenFull::Fail);
    let output_qos = qos(true, false, OUTPUT_DEPTH, WhenFull::Fail);
    let latched_qos = qos(true, true, 1, WhenFull::DEFAULT);
    // A controller that requests this lease is told the node is gone (a liveliness-changed
    // event) within it, instead of only seeing targets stop. The vendored RustDDS asserts
    // AUTOMATIC liveliness from its discovery loop every third of the shortest such lease.
    let target_qos = command_qos
        .clone()
        .liveliness(Liveliness::Automatic)
        .liveliness_lease(Some(Duration::from_secs_f64(
            core.settings().node.target_liveliness_lease,
        )));

    let angles_topic = topic!(LegJointAngles, &n.angles, command_qos);
    let target_topic = topic!(PoseStamped, &n.foot_target, target_qos);
    let states_topic = topic!(JointState, &n.states, command_qos);
    let pelvis_topic = topic!(PoseStamped, &n.pelvis, tracking_qos);
    let femur_topic = topic!(PoseStamped, &n.femur, tracking_qos);
    let tibia_topic = topic!(PoseStamped, &n.tibia, tracking_qos);
    let error_topic = topic!(ModelError, &n.model_error, measure_qos);
    let joints_topic = topic!(JointState, &n.joint_states, measure_qos);
    let urdf_topic = topic!(StringMsg, &n.robot_description, latched_qos);
    let diag_topic = topic!(DiagnosticArray, &n.diagnostics, output_qos);
    let tf_topic = topic!(TFMessage, &n.tf, measure_qos);
    let tf_static_topic = topic!(TFMessage, &n.tf_static, latched_qos);
    let calibration_topic = topic!(KneeCalibration, &n.knee_calibration, latched_qos);

    let mut out = Outputs {
        foot_target: TargetWriter::new(&mut node, &target_topic, &target_qos)?,
        model_error: node
            .create_publisher(&error_topic, Some(measure_qos.clone()))
            .map_err(ros("publisher"))?,
        joint_states: node
            .create_publisher(&joints_topic, Some(measure_qos.clone()))
            .map_err(ros("publisher"))?,
        robot_description: node
            .create_publisher(&urdf_topic, Some(latched_qos.clone()))
            .map_err(ros("publisher"))?,
        diagnostics: node
            .create_publisher(&diag_topic, Some(output_qos.clone()))
            .map_err(ros("publisher"))?,
        tf: node
            .create_publisher(&tf_topic, Some(measure_qos.clone()))
            .map_err(ros("publisher"))?,
        tf_static: node
            .create_publisher(&tf_static_topic, Some(latched_qos.clone()))
            .map_err(ros("publisher"))?,
        knee_calibration: node
            .create_publisher(&calibration_topic, Some(latched_qos.clone()))
            .map_err(ros("publisher"))?,
        diagnostics_sends: RefCell::default(),
    };
    let servers = ParamServers::new(&mut node)?;
    let service_qos = QosProfile::publisher_default().history(History::KeepLast { depth: 10 });
    let apply_server: Server<TriggerRequest, TriggerResponse> = node
        .create_server(
            ServiceMapping::Enhanced,
            &Name::new(&node.fully_qualified_name(), "apply_calibration")
                .map_err(ros("service name"))?,
            &ServiceTypeName::new("std_srvs", "Trigger"),
            service_qos.clone(),
            service_qos,
        )
        .map_err(ros("apply_calibration service"))?;

    let spinner = node.spinner().map_err(ros("spinner"))?;
    let spin = tokio::spawn(spinner.spin());

    // One node per name, checked before anything is published.
    let own = [context.participant_entities_info().gid()];
    let wait = Duration::from_secs_f64(core.settings().node.startup_discovery_wait);
    let fqn = node.fully_qualified_name();
    if let Some(participant) = another_node_named(&mut node, &context, &fqn, &own, wait).await? {
        node.stop_spinner();
        return Err(NodeError::Duplicate {
            name: fqn,
            participant,
        });
    }

    // Inputs only now: a command queued while the node was not yet listening would be
    // judged late against a stream that starts with it.
    let angles_sub = node
        .create_subscription::<LegJointAngles>(&angles_topic, Some(command_qos.clone()))
        .map_err(ros("subscription"))?;
    let states_sub = node
        .create_subscription::<JointState>(&states_topic, Some(command_qos.clone()))
        .map_err(ros("subscription"))?;
    let pelvis_sub = node
        .create_subscription::<PoseStamped>(&pelvis_topic, Some(tracking_qos.clone()))
        .map_err(ros("subscription"))?;
    let femur_sub = node
        .create_subscription::<PoseStamped>(&femur_topic, Some(tracking_qos.clone()))
        .map_err(ros("subscription"))?;
    let tibia_sub = node
        .create_subscription::<PoseStamped>(&tibia_topic, Some(tracking_qos.clone()))
        .map_err(ros("subscription"))?;
    out.description(core.urdf().to_owned());
    out.static_tf(core.static_tf());
    out.diagnostics(core.diagnostics(Instant::now()));
    tracing::info!(
        "leg_dh node {} up (domain {domain}): {} -> {}, tracking {} {} {}",
        id.fully_qualified(),
        n.angles,
        n.foot_target,
        n.pelvis,
        n.femur,
        n.tibia
    );
    rosout!(node, ros2_client::ros2::LogLevel::Info, "leg_dh node up");

    use tokio::signal::unix::{signal, SignalKind};
    // Both registered once, before the loop. A `tokio::signal::ctrl_c()` future made anew
    // in each `select!` turn only sees signals delivered after it subscribes, and is
    // dropped when another branch wins, so a SIGINT could in principle fall between two
    // turns (not reproduced: see the flood test in tests/harness/test_node_lifecycle.py).
    let mut sigint = signal(SignalKind::interrupt())
        .map_err(|e| NodeError::Ros(format!("SIGINT handler: {e}")))?;
    let mut sigterm = signal(SignalKind::terminate())
        .map_err(|e| NodeError::Ros(format!("SIGTERM handler: {e}")))?;
    // A hang-up (the operator's terminal closed) and SIGUSR1 would otherwise end the process
    // at once, without the farewell to peers; the node has nothing to reload, so both stop
    // it as SIGINT does.
    let mut sighup =
        signal(SignalKind::hangup()).map_err(|e| NodeError::Ros(format!("SIGHUP handler: {e}")))?;
    let mut sigusr1 = signal(SignalKind::user_defined1())
        .map_err(|e| NodeError::Ros(format!("SIGUSR1 handler: {e}")))?;
    // The streams borrow the subscriptions; they end with this block, before shutdown.
    {
        let mut angles = pin!(angles_sub.async_stream());
        let mut states = pin!(states_sub.async_stream());
        let mut pelvis = pin!(pelvis_sub.async_stream());
        let mut femur = pin!(femur_sub.async_stream());
        let mut tibia = pin!(tibia_sub.async_stream());
        let mut get_req = pin!(servers.get.receive_request_stream());
        let mut types_req = pin!(servers.types.receive_request_stream());
        let mut set_req = pin!(servers.set.receive_request_stream());
        let mut atomic_req = pin!(servers.atomic.receive_request_stream());
        let mut list_req = pin!(servers.list.receive_request_stream());
        let mut describe_req = pin!(servers.describe.receive_request_stream());
        let mut apply_req = pin!(apply_server.receive_request_stream());
        // The learned estimate: at most once a second, and only while learning.
        let mut learn_timer = tokio::time::interval(Duration::from_secs(1));
        // Staleness is checked after every pose and, without poses, when the core says a
        // body will go stale (no polling: a running tracker costs no timer wake-ups).
        let far = || tokio::time::Instant::now() + Duration::from_secs(3600);
        let mut staleness = pin!(tokio::time::sleep_until(far()));
        // The schema bounds the period to [0.01, 60] s.
        let period = |s: &Settings| Duration::from_secs_f64(s.node.diagnostics_period);
        let mut diag_timer = tokio::time::interval(period(core.settings()));
        // Rejections: one log and /rosout line per reason and second, one immediate
        // /diagnostics per reason and period (the periodic one carries the rest).
        let mut throttles = Throttles {
            log: Throttle::new(Duration::from_secs(1)),
            diag: Throttle::new(period(core.settings())),
        };

        let on_target =
            |node: &mut Node, out: &mut Outputs, core: &mut Core, target: PoseStamped| {
                let r = out.foot_target.send(node, target);
                core.target_sent(r.is_ok());
                let mut changed = logged(
                    Some(&*node),
                    &mut core.state.commands.targets,
                    "foot_target",
                    r,
                );
                let after = Duration::from_secs_f64(core.settings().node.target_writer_reset_after);
                if core.state.commands.targets.reset_due(Instant::now(), after) {
                    replace_target_writer(
                        node,
                        out,
                        (&target_topic, &target_qos),
                        core.state.commands.targets.resets,
                        after,
                    );
                    changed = true;
                }
                if changed {
                    out.diagnostics(core.diagnostics(Instant::now()));
                }
            };
        let on_pose =
            |node: &Node, core: &mut Core, out: &Outputs, body: Body, msg: PoseStamped| {
                let mut changed = false;
                let outputs = core.on_pose(body, &msg, Instant::now());
                if let Some(tf) = outputs.pelvis_tf {
                    let r = send(&out.tf, tf);
                    changed |= logged(Some(node), &mut core.state.outputs.tf, "tf", r);
                }
                for (error, joints, tf) in outputs.samples {
                    if let Some(tf) = tf {
                        let r = send(&out.tf, tf);
                        changed |= logged(Some(node), &mut core.state.outputs.tf, "tf", r);
                    }
                    let r = send(&out.model_error, error);
                    changed |= logged(
                        Some(node),
                        &mut core.state.outputs.model_error,
                        "model_error",
                        r,
                    );
                    let r = send(&out.joint_states, joints);
                    changed |= logged(
                        Some(node),
                        &mut core.state.outputs.joint_states,
                        "joint_states",
                        r,
                    );
                }
                if changed {
                    out.diagnostics(core.diagnostics(Instant::now()));
                }
            };
        let check_staleness = |node: &Node, out: &Outputs, core: &mut Core| {
            let now = Instant::now();
            if let Some(stale) = core.tick(now) {
                if stale {
                    tracing::warn!("tracking stale");
                    rosout!(
                        *node,
                        ros2_client::ros2::LogLevel::Warn,
                        "tracking stale: no pose within tracking_timeout"
                    );
                } else {
                    tracing::info!("tracking fresh");
                }
                out.diagnostics(core.diagnostics(now));
            }
            let now = Instant::now();
            match core.next_tick(now) {
                Some(due) => tokio::time::Instant::now() + due.saturating_duration_since(now),
                None => far(),
            }
        };
        // An accepted parameter request: announced on /parameter_events, applied to the
        // core, and the outputs that depend on the model refreshed.
        let apply = |node: &Node, core: &mut Core, out: &Outputs, applied: Accepted| {
            for (name, value) in &applied.changed {
                tracing::info!("parameter {name} set to {value}");
            }
            let event = ros2_client::parameters::raw::ParameterEvent {
                stamp: node.time_now().into(),
                node: node.fully_qualified_name(),
                new_parameters: Vec::new(),
                changed_parameters: applied
                    .changed
                    .iter()
                    .map(|(name, value)| to_raw(name, value))
                    .collect(),
                deleted_parameters: Vec::new(),
            };
            if let Err(e) = parameter_events.publish(event) {
                tracing::warn!("parameter event not published: {e:?}");
            }
            core.apply(applied);
            out.description(core.urdf().to_owned());
            out.static_tf(core.static_tf());
        };

        let mut dds_timer = tokio::time::interval(dds_watch::PERIOD);
        loop {
            let mut applied = None;
            // A tracked pose, whichever body: handled after the select, in one place.
            let mut pose = None;
            tokio::select! {
                _ = sigint.recv() => { tracing::info!("SIGINT: shutting down"); break; }
                _ = sigterm.recv() => { tracing::info!("SIGTERM: shutting down"); break; }
                _ = sighup.recv() => { tracing::info!("SIGHUP: shutting down"); break; }
                _ = sigusr1.recv() => { tracing::info!("SIGUSR1: shutting down"); break; }
                Some(r) = angles.next() => match r {
                    Ok((msg, _)) => match core.on_angles(&msg, Instant::now()) {
                        Ok(target) => on_target(&mut node, &mut out, &mut core, target),
                        Err(e) => on_rejected(&node, &out, &mut core, &mut throttles, "desired_joint_angles", &e),
                    },
                    Err(e) => on_read_error(&node, &out, &mut core, &mut throttles, Input::Command(0), &n.angles, &e),
                },
                Some(r) = states.next() => match r {
                    Ok((msg, _)) => match core.on_joint_state(&msg, Instant::now()) {
                        Ok(target) => on_target(&mut node, &mut out, &mut core, target),
                        Err(e) => on_rejected(&node, &out, &mut core, &mut throttles, "desired_joint_states", &e),
                    },
                    Err(e) => on_read_error(&node, &out, &mut core, &mut throttles, Input::Command(1), &n.states, &e),
                },
                Some(r) = pelvis.next() => pose = Some((Body::Pelvis, r)),
                Some(r) = femur.next() => pose = Some((Body::Femur, r)),
                Some(r) = tibia.next() => pose = Some((Body::Tibia, r)),
                _ = &mut staleness => staleness.as_mut().reset(check_staleness(&node, &out, &mut core)),
                _ = diag_timer.tick() => out.diagnostics(core.diagnostics(Instant::now())),
                _ = dds_timer.tick() => if let Err(why) = dds_watch.check() {
                    dds_lost(&node, &out, &id.name, &why);
                    return Err(NodeError::DdsLost(why));
                },
                _ = learn_timer.tick() => if let Some(msg) = core.learn_tick() {
                    if let Err(why) = send(&out.knee_calibration, msg) {
                        tracing::warn!("knee_calibration not sent: {why}");
                    }
                },
                Some(r) = apply_req.next() => if let Ok((id, _)) = r {
                    // The estimate as one atomic parameter request, through the same gate
                    // as any client's, so it shows on /parameter_events and in a dump.
                    let response = match core.calibration_request() {
                        Err(why) => TriggerResponse { success: false, message: why },
                        Ok(request) => {
                            let raw = request
                                .iter()
                                .map(|(name, v)| to_raw(name, v))
                                .collect();
                            let (result, a) = gate.set_atomically(raw);
                            applied = a;
                            TriggerResponse {
                                success: result.successful,
                                message: if result.successful {
                                    format!(
                                        "applied: {}",
                                        request.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>().join(", ")
                                    )
                                } else {
                                    result.reason
                                },
                            }
                        }
                    };
                    if response.success {
                        tracing::info!("apply_calibration: {}", response.message);
                    } else {
                        let line = format!("apply_calibration refused: {}", response.message);
                        throttled_warn(&node, &mut throttles.log, "apply_calibration refused", &line);
                    }
                    logged_response("apply_calibration", apply_server.async_send_response(id, response).await);
                },
                Some(r) = get_req.next() => if let Ok((id, req)) = r {
                    let values = gate.get(&req.names);
                    logged_response("get_parameters", servers.get.async_send_response(id, rcl::GetParametersResponse { values }).await);
                },
                Some(r) = types_req.next() => if let Ok((id, req)) = r {
                    let values = gate.types(&req.names);
                    logged_response("get_parameter_types", servers.types.async_send_response(id, rcl::GetParameterTypesResponse { values }).await);
                },
                Some(r) = list_req.next() => if let Ok((id, req)) = r {
                    let result = gate.list(&req.prefixes, req.depth);
                    logged_response("list_parameters", servers.list.async_send_response(id, rcl::ListParametersResponse { result }).await);
                },
                Some(r) = describe_req.next() => if let Ok((id, req)) = r {
                    let values = gate.describe(&req.names);
                    logged_response("describe_parameters", servers.describe.async_send_response(id, rcl::DescribeParametersResponse { values }).await);
                },
                Some(r) = set_req.next() => if let Ok((id, req)) = r {
                    let (results, a) = gate.set(req.parameter);
                    for r in results.iter().filter(|r| !r.successful) {
                        let line = format!("parameter set refused: {}", r.reason);
                        throttled_warn(&node, &mut throttles.log, "parameter set refused", &line);
                    }
                    applied = a;
                    logged_response("set_parameters", servers.set.async_send_response(id, rcl::SetParametersResponse { results }).await);
                },
                Some(r) = atomic_req.next() => if let Ok((id, req)) = r {
                    let (result, a) = gate.set_atomically(req.parameter);
                    if !result.successful {
                        let line = format!("parameter set refused: {}", result.reason);
                        throttled_warn(&node, &mut throttles.log, "parameter set refused", &line);
                    }
                    applied = a;
                    logged_response("set_parameters_atomically", servers.atomic.async_send_response(id, rcl::SetParametersAtomicallyResponse { result }).await);
                },
            }
            if let Some((body, r)) = pose {
                match r {
                    Ok((msg, _)) => {
                        on_pose(&node, &mut core, &out, body, msg);
                        log_tracking_faults(&node, &out, &mut core, &mut throttles);
                        staleness
                            .as_mut()
                            .reset(check_staleness(&node, &out, &mut core));
                    }
                    Err(e) => {
                        let topic = [&n.pelvis, &n.femur, &n.tibia][body as usize];
                        on_read_error(
                            &node,
                            &out,
                            &mut core,
                            &mut throttles,
                            Input::Pose(body),
                            topic,
                            &e,
                        );
                    }
                }
            }
            if let Some(a) = applied {
                let old_period = period(core.settings());
                apply(&node, &mut core, &out, a);
                let new_period = period(core.settings());
                if new_period != old_period {
                    diag_timer = tokio::time::interval(new_period);
                    throttles.diag.set_period(new_period);
                }
                // tracking_timeout may have changed.
                staleness
                    .as_mut()
                    .reset(check_staleness(&node, &out, &mut core));
            }
        }
    }

    tracing::info!("at shutdown: {}", core.state.commands);
    // Stop the spinner first (it serves discovery), then the endpoints.
    node.stop_spinner();
    match tokio::time::timeout(Duration::from_secs(2), spin).await {
        Ok(Ok(Ok(()))) => {}
        Ok(Ok(Err(e))) => tracing::debug!("spinner ended with {e:?}"),
        Ok(Err(e)) => tracing::debug!("spinner task: {e}"),
        Err(_) => tracing::debug!("spinner did not stop within 2 s"),
    }
    // Endpoints, then the participant: each goes with a dispose that peers act on.
    drop(servers);
    drop(apply_server);
    drop(out);
    drop((angles_sub, states_sub, pelvis_sub, femur_sub, tibia_sub));
    drop(node);
    drop(context);
    Ok(())
}
