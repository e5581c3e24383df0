//! The node's DDS endpoints: names resolved and checked, QoS, topics, publishers,
//! subscriptions and services, made in the order start-up needs (outputs and services
//! first, inputs only once the node is sure to be the only one of its name), and the
//! farewell that takes them down so peers hear of each.

use std::cell::RefCell;
use std::pin::pin;
use std::time::Duration;

use futures::StreamExt;
use ros2_client::dds::rustdds::Topic;
use ros2_client::qos::{Durability, History, Liveliness, QosProfile, Reliability, WhenFull};
use ros2_client::rcl_interfaces as rcl;
use ros2_client::{
    rosout, Context, MessageTypeName, Name, Node, Publisher, Server, ServiceMapping,
    ServiceTypeName, Subscription,
};

use super::args::RosArgs;
use super::diagnostics::SendStats;
use super::error::{ros, NodeError};
use super::messages::{
    DiagnosticArray, JointState, KneeCalibration, LegJointAngles, ModelError, PoseStamped,
    RosMessage, StringMsg, TFMessage, TriggerRequest, TriggerResponse,
};
use super::publish::{logged, send};
use super::target_writer::TargetWriter;
use crate::params::{NodeId, Settings};

/// Depth of the command subscriptions and the foot-target publisher: a burst of 1,000
/// commands is answered in full (the burst benchmark), at no cost when quiet.
pub const COMMAND_DEPTH: usize = 1000;
/// Depth of tracking subscriptions (best-effort) and of the measurement outputs: 100 ms
/// of a 1 kHz tracker.
pub const TRACKING_DEPTH: usize = 100;
/// Depth of the other outputs (diagnostics).
pub const OUTPUT_DEPTH: usize = 10;

/// A participant that discovers by SPDP multicast but neither joins nor advertises the
/// user-traffic multicast group: peers send it user data by unicast, and samples
/// multicast to other participants' readers do not wake its event loop.
pub fn new_context(domain: u16) -> ros2_client::CreateResult<Context> {
    let participant = ros2_client::dds::rustdds::DomainParticipantBuilder::new(domain)
        .user_traffic_multicast(false)
        .build()?;
    Context::from_domain_participant(participant)
}

/// `ROS_DOMAIN_ID`, which ros2-client 0.12.1 does not read itself.
pub fn domain_id() -> Result<u16, NodeError> {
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
pub struct Names {
    /// `topics.desired_joint_angles` (`leg_msgs/msg/LegJointAngles` commands).
    pub angles: String,
    /// `topics.desired_joint_states` (`sensor_msgs/msg/JointState` commands).
    pub states: String,
    /// `tracking.pelvis_topic` (`geometry_msgs/msg/PoseStamped`).
    pub pelvis: String,
    /// `tracking.femur_topic` (`geometry_msgs/msg/PoseStamped`).
    pub femur: String,
    /// `tracking.tibia_topic` (`geometry_msgs/msg/PoseStamped`).
    pub tibia: String,
    /// `topics.foot_target` (`geometry_msgs/msg/PoseStamped`).
    pub foot_target: String,
    /// `topics.model_error` (`leg_msgs/msg/ModelError`).
    pub model_error: String,
    /// `topics.joint_states` (`sensor_msgs/msg/JointState`).
    pub joint_states: String,
    /// `topics.robot_description` (`std_msgs/msg/String`).
    pub robot_description: String,
    /// `topics.diagnostics` (`diagnostic_msgs/msg/DiagnosticArray`).
    pub diagnostics: String,
    /// `topics.tf` (`tf2_msgs/msg/TFMessage`).
    pub tf: String,
    /// `topics.tf_static` (`tf2_msgs/msg/TFMessage`).
    pub tf_static: String,
    /// `topics.knee_calibration` (`leg_msgs/msg/KneeCalibration`).
    pub knee_calibration: String,
}

impl Names {
    /// Resolves and checks that no two endpoints share a name: an output on an input
    /// would feed the node its own messages, and two outputs on one topic would mix
    /// types or meanings.
    pub fn new(args: &RosArgs, id: &NodeId, s: &Settings) -> Result<Self, NodeError> {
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
        let all = names.by_parameter();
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

    /// Each name with the parameter that sets it.
    fn by_parameter(&self) -> [(&'static str, &String); 13] {
        [
            ("topics.desired_joint_angles", &self.angles),
            ("topics.desired_joint_states", &self.states),
            ("tracking.pelvis_topic", &self.pelvis),
            ("tracking.femur_topic", &self.femur),
            ("tracking.tibia_topic", &self.tibia),
            ("topics.foot_target", &self.foot_target),
            ("topics.model_error", &self.model_error),
            ("topics.joint_states", &self.joint_states),
            ("topics.robot_description", &self.robot_description),
            ("topics.diagnostics", &self.diagnostics),
            ("topics.tf", &self.tf),
            ("topics.tf_static", &self.tf_static),
            ("topics.knee_calibration", &self.knee_calibration),
        ]
    }
}

/// The QoS of each kind of endpoint. Outputs never wait for send-window space: the node
/// has one thread, and a subscriber that stops acknowledging (a hung controller) must not
/// hold up command checks, the other outputs or the staleness check; the sample is
/// dropped and counted instead. The description is published only at start and on a
/// parameter change, and dropping it would leave an outdated model latched, so it may
/// wait (100 ms at most).
struct Qos {
    command: QosProfile,
    tracking: QosProfile,
    measure: QosProfile,
    output: QosProfile,
    latched: QosProfile,
    /// Commands' QoS with the liveliness lease a controller may request: it is then told
    /// the node is gone (a liveliness-changed event) within it, instead of only seeing
    /// targets stop. The vendored RustDDS asserts AUTOMATIC liveliness from its
    /// discovery loop every third of the shortest such lease.
    target: QosProfile,
}

impl Qos {
    fn new(s: &Settings) -> Self {
        let command = qos(true, false, COMMAND_DEPTH, WhenFull::Fail);
        Self {
            target: command
                .clone()
                .liveliness(Liveliness::Automatic)
                .liveliness_lease(Some(Duration::from_secs_f64(
                    s.node.target_liveliness_lease,
                ))),
            command,
            tracking: qos(false, false, TRACKING_DEPTH, WhenFull::Fail),
            measure: qos(true, false, TRACKING_DEPTH, WhenFull::Fail),
            output: qos(true, false, OUTPUT_DEPTH, WhenFull::Fail),
            latched: qos(true, true, 1, WhenFull::DEFAULT),
        }
    }
}

/// Every publisher.
pub struct Outputs {
    /// Foot targets (`geometry_msgs/msg/PoseStamped`), through a replaceable writer.
    pub foot_target: TargetWriter,
    /// Model versus measured (`leg_msgs/msg/ModelError`).
    pub model_error: Publisher<ModelError>,
    /// Measured joints, URDF names (`sensor_msgs/msg/JointState`).
    pub joint_states: Publisher<JointState>,
    /// The URDF (`std_msgs/msg/String`, transient local).
    pub robot_description: Publisher<StringMsg>,
    /// Status (`diagnostic_msgs/msg/DiagnosticArray`).
    pub diagnostics: Publisher<DiagnosticArray>,
    /// The tracked leg (`tf2_msgs/msg/TFMessage`).
    pub tf: Publisher<TFMessage>,
    /// The URDF's fixed joints (`tf2_msgs/msg/TFMessage`, transient local).
    pub tf_static: Publisher<TFMessage>,
    /// What the node learns of the knee (`leg_msgs/msg/KneeCalibration`, transient local).
    pub knee_calibration: Publisher<KneeCalibration>,
    /// `/parameter_events` (`rcl_interfaces/msg/ParameterEvent`).
    pub parameter_events: Publisher<ros2_client::parameters::raw::ParameterEvent>,
    /// Diagnostics cannot report their own failures; they are only logged.
    pub diagnostics_sends: RefCell<SendStats>,
}

impl Outputs {
    /// Publishes /diagnostics; a refusal is counted and logged only.
    pub fn diagnostics(&self, array: DiagnosticArray) {
        let r = send(&self.diagnostics, array);
        logged(
            None,
            &mut self.diagnostics_sends.borrow_mut(),
            "/diagnostics",
            r,
        );
    }

    /// Publishes /tf_static, when there is one (with `publish_tf`).
    pub fn static_tf(&self, tf: Option<TFMessage>) {
        if let Some(tf) = tf {
            if let Err(why) = send(&self.tf_static, tf) {
                tracing::warn!("/tf_static not sent: {why}");
            }
        }
    }

    /// Publishes the URDF on /robot_description.
    pub fn description(&self, urdf: String) {
        if let Err(why) = send(&self.robot_description, StringMsg { data: urdf }) {
            tracing::warn!("/robot_description not sent: {why}");
        }
    }
}

/// The six rcl_interfaces parameter services, served by the node itself (see
/// [`super::param_gate::ParamGate`]), and `~/apply_calibration`.
pub struct Services {
    /// `~/get_parameters`.
    pub get: Server<rcl::GetParametersRequest, rcl::GetParametersResponse>,
    /// `~/get_parameter_types`.
    pub types: Server<rcl::GetParameterTypesRequest, rcl::GetParameterTypesResponse>,
    /// `~/set_parameters`.
    pub set: Server<rcl::SetParametersRequest, rcl::SetParametersResponse>,
    /// `~/set_parameters_atomically`.
    pub atomic: Server<rcl::SetParametersRequest, rcl::SetParametersAtomicallyResponse>,
    /// `~/list_parameters`.
    pub list: Server<rcl::ListParametersRequest, rcl::ListParametersResponse>,
    /// `~/describe_parameters`.
    pub describe: Server<rcl::DescribeParametersRequest, rcl::DescribeParametersResponse>,
    /// `~/apply_calibration` (`std_srvs/srv/Trigger`): applies the learned estimate.
    pub apply_calibration: Server<TriggerRequest, TriggerResponse>,
}

/// The subscriptions, made last.
pub struct Inputs {
    /// Commands (`leg_msgs/msg/LegJointAngles`).
    pub angles: Subscription<LegJointAngles>,
    /// Commands by canonical joint name (`sensor_msgs/msg/JointState`).
    pub states: Subscription<JointState>,
    /// Pelvis rigid body poses (`geometry_msgs/msg/PoseStamped`).
    pub pelvis: Subscription<PoseStamped>,
    /// Femur rigid body poses (`geometry_msgs/msg/PoseStamped`).
    pub femur: Subscription<PoseStamped>,
    /// Tibia rigid body poses (`geometry_msgs/msg/PoseStamped`).
    pub tibia: Subscription<PoseStamped>,
}

/// The node's topics and the QoS of each, made once.
pub struct Endpoints {
    qos: Qos,
    angles: Topic,
    states: Topic,
    pelvis: Topic,
    femur: Topic,
    tibia: Topic,
}

impl Endpoints {
    /// Every topic, the publishers and the services of a node running `s`.
    pub fn new(
        context: &Context,
        node: &mut Node,
        names: &Names,
        s: &Settings,
    ) -> Result<(Self, Outputs, Services), NodeError> {
        let qos = Qos::new(s);
        macro_rules! topic {
            ($ty:ty, $name:expr, $qos:expr) => {{
                let name = Name::parse($name).map_err(ros("topic name"))?;
                node.create_topic(&name, type_name::<$ty>(), &$qos)
                    .map_err(ros("creating a topic"))?
            }};
        }
        macro_rules! publisher {
            ($ty:ty, $name:expr, $qos:expr) => {{
                let topic = topic!($ty, $name, $qos);
                node.create_publisher(&topic, Some($qos.clone()))
                    .map_err(ros("publisher"))?
            }};
        }
        let n = names;
        let target_topic = topic!(PoseStamped, &n.foot_target, qos.target);
        let outputs = Outputs {
            foot_target: TargetWriter::new(node, target_topic, qos.target.clone())?,
            model_error: publisher!(ModelError, &n.model_error, qos.measure),
            joint_states: publisher!(JointState, &n.joint_states, qos.measure),
            robot_description: publisher!(StringMsg, &n.robot_description, qos.latched),
            diagnostics: publisher!(DiagnosticArray, &n.diagnostics, qos.output),
            tf: publisher!(TFMessage, &n.tf, qos.measure),
            tf_static: publisher!(TFMessage, &n.tf_static, qos.latched),
            knee_calibration: publisher!(KneeCalibration, &n.knee_calibration, qos.latched),
            parameter_events: node
                .create_publisher(&context.get_parameter_events_topic(), None)
                .map_err(ros("parameter events publisher"))?,
            diagnostics_sends: RefCell::default(),
        };
        let services = Self::services(node)?;
        let endpoints = Self {
            angles: topic!(LegJointAngles, &n.angles, qos.command),
            states: topic!(JointState, &n.states, qos.command),
            pelvis: topic!(PoseStamped, &n.pelvis, qos.tracking),
            femur: topic!(PoseStamped, &n.femur, qos.tracking),
            tibia: topic!(PoseStamped, &n.tibia, qos.tracking),
            qos,
        };
        Ok((endpoints, outputs, services))
    }

    fn services(node: &mut Node) -> Result<Services, NodeError> {
        let fq = node.fully_qualified_name();
        // Reliable, keep-last 10: a client's burst of requests is answered in full.
        let q = QosProfile::publisher_default().history(History::KeepLast { depth: 10 });
        macro_rules! server {
            ($pkg:expr, $name:expr, $ty:expr) => {
                node.create_server(
                    ServiceMapping::Enhanced,
                    &Name::new(&fq, $name).map_err(ros("service name"))?,
                    &ServiceTypeName::new($pkg, $ty),
                    q.clone(),
                    q.clone(),
                )
                .map_err(ros("service"))?
            };
        }
        let rcl = "rcl_interfaces";
        Ok(Services {
            get: server!(rcl, "get_parameters", "GetParameters"),
            types: server!(rcl, "get_parameter_types", "GetParameterTypes"),
            set: server!(rcl, "set_parameters", "SetParameters"),
            atomic: server!(rcl, "set_parameters_atomically", "SetParametersAtomically"),
            list: server!(rcl, "list_parameters", "ListParameters"),
            describe: server!(rcl, "describe_parameters", "DescribeParameters"),
            apply_calibration: server!("std_srvs", "apply_calibration", "Trigger"),
        })
    }

    /// The subscriptions. Made only once the node is sure to run: a command queued while
    /// the node was not yet listening would be judged late against a stream that starts
    /// with it.
    pub fn inputs(&self, node: &mut Node) -> Result<Inputs, NodeError> {
        let q = &self.qos;
        macro_rules! sub {
            ($topic:expr, $qos:expr) => {
                node.create_subscription(&$topic, Some($qos.clone()))
                    .map_err(ros("subscription"))?
            };
        }
        Ok(Inputs {
            angles: sub!(self.angles, q.command),
            states: sub!(self.states, q.command),
            pelvis: sub!(self.pelvis, q.tracking),
            femur: sub!(self.femur, q.tracking),
            tibia: sub!(self.tibia, q.tracking),
        })
    }
}

/// A participant that announces a node named `fqn` within `wait` of discovery, other
/// than `own`: the ROS graph's `ros_discovery_info`, read transient-local so a node that
/// announced itself before this one started is heard too.
pub async fn another_node_named(
    node: &mut Node,
    context: &Context,
    wait: Duration,
) -> Result<Option<String>, NodeError> {
    use ros2_client::entities_info::ParticipantEntitiesInfo;
    let own = context.participant_entities_info().gid();
    let fqn = node.fully_qualified_name();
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
                if info.gid() != own && info.nodes().iter().any(|n| n.fully_qualified_name() == fqn)
                {
                    return Ok(Some(format!("{:?}", info.gid())));
                }
            }
            Ok(Some(Err(e))) => tracing::debug!("ros_discovery_info: {e:?}"),
        }
    }
}

/// Takes the node down so that every peer hears of each endpoint: the spinner first (it
/// serves discovery), then the endpoints, then the participant, each going with a dispose
/// that peers act on.
pub async fn farewell(
    node: Node,
    context: Context,
    spin: tokio::task::JoinHandle<ros2_client::CreateResult<()>>,
    endpoints: (Services, Outputs, Inputs),
) {
    node.stop_spinner();
    match tokio::time::timeout(Duration::from_secs(2), spin).await {
        Ok(Ok(Ok(()))) => {}
        Ok(Ok(Err(e))) => tracing::debug!("spinner ended with {e:?}"),
        Ok(Err(e)) => tracing::debug!("spinner task: {e}"),
        Err(_) => tracing::debug!("spinner did not stop within 2 s"),
    }
    drop(endpoints);
    drop(node);
    drop(context);
}

/// Says, wherever it still can, that the DDS threads have stopped, and makes sure the
/// process ends soon whatever shutdown then does with a half-dead participant.
pub fn dds_lost(node: &Node, out: &Outputs, status: super::messages::DiagnosticStatus, why: &str) {
    tracing::error!("{why}");
    rosout!(*node, ros2_client::ros2::LogLevel::Error, "{}", why);
    out.diagnostics(super::diagnostics::array(
        super::messages::Time::now(),
        vec![status],
    ));
    // Within the second a supervisor is promised, even if dropping the participant hangs.
    std::thread::spawn(|| {
        std::thread::sleep(Duration::from_millis(500));
        std::process::exit(1); // what the binary returns for any error
    });
}
