//! The ros2-client glue: endpoints with explicit QoS, the spinner (discovery and the
//! parameter services), the event loop and shutdown. No decisions are made here; they
//! are all in [`Core`].

use std::cell::RefCell;
use std::pin::pin;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use futures::StreamExt;
use ros2_client::qos::{Durability, History, QosProfile, Reliability, WhenFull};
use ros2_client::{
    rosout, Context, MessageTypeName, Name, Node, NodeName, NodeOptions, ParameterValue, Publisher,
    WriteError,
};
use serde::Serialize;
use tokio::sync::mpsc;

use super::args::RosArgs;
use super::core::Core;
use super::diagnostics::SendStats;
use super::messages::{
    DiagnosticArray, JointState, LegJointAngles, ModelError, PoseStamped, RosMessage, StringMsg,
};
use super::param_gate::ParamGate;
use super::params::{self, Params, Settings};
use crate::measure::Body;

/// Depth of the command subscriptions and the foot-target publisher: a burst of 1,000
/// commands is answered in full (the benchmark), at no cost when quiet.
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
    Params(#[from] params::ParamError),
    #[error("cannot read parameter file {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("ROS_DOMAIN_ID '{0}' is not a domain id (0..=232)")]
    DomainId(String),
    #[error("ROS 2: {0}")]
    Ros(String),
    #[error(transparent)]
    Core(#[from] super::core::CoreError),
}

fn ros<E: std::fmt::Debug>(what: &str) -> impl FnOnce(E) -> NodeError + '_ {
    move |e| NodeError::Ros(format!("{what}: {e:?}"))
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

/// Runs `leg_dh node ARGS...` until SIGINT or SIGTERM.
pub fn run(args: &[String]) -> Result<(), NodeError> {
    let ros_args = RosArgs::parse(args)?;
    let mut texts = Vec::new();
    for path in &ros_args.params_files {
        texts.push(
            std::fs::read_to_string(path).map_err(|source| NodeError::Io {
                path: path.display().to_string(),
                source,
            })?,
        );
    }
    let settings = params::load(&texts, &ros_args.params)?;
    // One thread: the event loop and the spinner share it, so a message costs one wake-up
    // of this thread (from RustDDS's own) rather than a hand-off between runtime threads.
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| NodeError::Ros(format!("tokio runtime: {e}")))?;
    runtime.block_on(run_async(ros_args, settings))
}

struct Outputs {
    foot_target: Publisher<PoseStamped>,
    model_error: Publisher<ModelError>,
    joint_states: Publisher<JointState>,
    robot_description: Publisher<StringMsg>,
    diagnostics: Publisher<DiagnosticArray>,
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
    match r {
        Ok(()) => match stats.sent() {
            Some(n) => {
                tracing::info!("{topic} sending again after {n} not sent");
                true
            }
            None => false,
        },
        Err(why) => {
            let first = stats.not_sent();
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

fn parameter_options(
    declared: &Params,
    gate: Arc<Mutex<ParamGate>>,
    tx: mpsc::UnboundedSender<Settings>,
) -> NodeOptions {
    let mut options = NodeOptions::new()
        .enable_rosout(true)
        .start_parameter_services(true);
    for (name, value) in declared {
        options = options.declare_parameter(name, value.clone());
    }
    let validate_gate = Arc::clone(&gate);
    options
        .parameter_validator(Box::new(move |name: &str, value: &ParameterValue| {
            validate_gate
                .lock()
                .map_err(|_| "parameter state unavailable".to_owned())?
                .validate(name, value)
        }))
        .parameter_set_action(Box::new(move |name: &str, value: &ParameterValue| {
            let settings = gate
                .lock()
                .map_err(|_| "parameter state unavailable".to_owned())?
                .apply(name, value)?;
            match settings {
                None => Ok(()),
                Some(settings) => {
                    tracing::info!("parameter {name} set to {value:?}");
                    tx.send(settings)
                        .map_err(|_| "the node is shutting down".to_owned())
                }
            }
        }))
}

async fn run_async(ros_args: RosArgs, settings: Settings) -> Result<(), NodeError> {
    let domain = domain_id()?;
    let context =
        Context::with_options(ros2_client::context::ContextOptions::new().domain_id(domain))
            .map_err(ros("creating the DDS participant"))?;
    let declared = params::declared(&settings)?;
    let gate = Arc::new(Mutex::new(ParamGate::new(declared.clone())));
    let (tx, mut rx) = mpsc::unbounded_channel::<Settings>();
    let node_name = NodeName::new(
        ros_args.namespace.as_deref().unwrap_or("/"),
        ros_args
            .node_name
            .as_deref()
            .unwrap_or(crate::config::NODE_NAME),
    )
    .map_err(ros("node name"))?;
    let mut node: Node = context
        .new_node(node_name, parameter_options(&declared, gate, tx))
        .map_err(ros("creating the node"))?;

    let mut core = Core::new(settings)?;
    let s = core.settings().clone();
    let t = &s.node.topics;
    let topic_name = |n: &str| ros_args.remap(n);

    macro_rules! topic {
        ($ty:ty, $name:expr, $qos:expr) => {{
            let n = topic_name($name);
            let name = Name::parse(&n).map_err(ros("topic name"))?;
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

    let angles_topic = topic!(LegJointAngles, &t.desired_joint_angles, command_qos);
    let states_topic = topic!(JointState, &t.desired_joint_states, command_qos);
    let pelvis_topic = topic!(PoseStamped, &s.config.tracking.pelvis_topic, tracking_qos);
    let femur_topic = topic!(PoseStamped, &s.config.tracking.femur_topic, tracking_qos);
    let tibia_topic = topic!(PoseStamped, &s.config.tracking.tibia_topic, tracking_qos);
    let target_topic = topic!(PoseStamped, &t.foot_target, command_qos);
    let error_topic = topic!(ModelError, &t.model_error, measure_qos);
    let joints_topic = topic!(JointState, &t.joint_states, measure_qos);
    let urdf_topic = topic!(StringMsg, &t.robot_description, latched_qos);
    let diag_topic = topic!(DiagnosticArray, &t.diagnostics, output_qos);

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
    let out = Outputs {
        foot_target: node
            .create_publisher(&target_topic, Some(command_qos.clone()))
            .map_err(ros("publisher"))?,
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
        diagnostics_sends: RefCell::default(),
    };

    let spinner = node.spinner().map_err(ros("spinner"))?;
    let spin = tokio::spawn(spinner.spin());

    out.description(core.urdf()?);
    out.diagnostics(core.diagnostics(Instant::now()));
    tracing::info!(
        "leg_dh node up (domain {domain}): {} -> {}, tracking {} {} {}",
        topic_name(&t.desired_joint_angles),
        topic_name(&t.foot_target),
        topic_name(&s.config.tracking.pelvis_topic),
        topic_name(&s.config.tracking.femur_topic),
        topic_name(&s.config.tracking.tibia_topic)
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
    // The streams borrow the subscriptions; they end with this block, before shutdown.
    {
        let mut angles = pin!(angles_sub.async_stream());
        let mut states = pin!(states_sub.async_stream());
        let mut pelvis = pin!(pelvis_sub.async_stream());
        let mut femur = pin!(femur_sub.async_stream());
        let mut tibia = pin!(tibia_sub.async_stream());
        // Staleness is checked after every pose and, without poses, when the core says a
        // body will go stale (no polling: a running tracker costs no timer wake-ups).
        let far = || tokio::time::Instant::now() + Duration::from_secs(3600);
        let mut staleness = pin!(tokio::time::sleep_until(far()));
        let period = |s: &Settings| Duration::from_secs_f64(s.node.diagnostics_period);
        let mut diag_timer = tokio::time::interval(period(core.settings()));

        let reject = |node: &Node,
                      out: &Outputs,
                      core: &Core,
                      source: &str,
                      e: &super::commands::Rejection| {
            tracing::warn!("{source} rejected: {e}");
            rosout!(
                *node,
                ros2_client::ros2::LogLevel::Warn,
                "{} rejected: {}",
                source,
                e
            );
            out.diagnostics(core.diagnostics(Instant::now()));
        };
        let on_target = |node: &Node, out: &Outputs, core: &mut Core, target: PoseStamped| {
            let r = send(&out.foot_target, target);
            core.target_sent(r.is_ok());
            if logged(Some(node), &mut core.commands.targets, "foot_target", r) {
                out.diagnostics(core.diagnostics(Instant::now()));
            }
        };
        let on_pose =
            |node: &Node, core: &mut Core, out: &Outputs, body: Body, msg: PoseStamped| {
                let mut changed = false;
                for (error, joints) in core.on_pose(body, &msg, Instant::now()) {
                    let r = send(&out.model_error, error);
                    changed |= logged(Some(node), &mut core.outputs.model_error, "model_error", r);
                    let r = send(&out.joint_states, joints);
                    changed |= logged(
                        Some(node),
                        &mut core.outputs.joint_states,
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

        loop {
            tokio::select! {
                _ = sigint.recv() => { tracing::info!("SIGINT: shutting down"); break; }
                _ = sigterm.recv() => { tracing::info!("SIGTERM: shutting down"); break; }
                Some(r) = angles.next() => match r {
                    Ok((msg, _)) => match core.on_angles(&msg, Instant::now()) {
                        Ok(target) => on_target(&node, &out, &mut core, target),
                        Err(e) => reject(&node, &out, &core, "desired_joint_angles", &e),
                    },
                    Err(e) => tracing::warn!("desired_joint_angles: unreadable message: {e:?}"),
                },
                Some(r) = states.next() => match r {
                    Ok((msg, _)) => match core.on_joint_state(&msg, Instant::now()) {
                        Ok(target) => on_target(&node, &out, &mut core, target),
                        Err(e) => reject(&node, &out, &core, "desired_joint_states", &e),
                    },
                    Err(e) => tracing::warn!("desired_joint_states: unreadable message: {e:?}"),
                },
                Some(r) = pelvis.next() => if let Ok((msg, _)) = r {
                    on_pose(&node, &mut core, &out, Body::Pelvis, msg);
                    staleness.as_mut().reset(check_staleness(&node, &out, &mut core));
                },
                Some(r) = femur.next() => if let Ok((msg, _)) = r {
                    on_pose(&node, &mut core, &out, Body::Femur, msg);
                    staleness.as_mut().reset(check_staleness(&node, &out, &mut core));
                },
                Some(r) = tibia.next() => if let Ok((msg, _)) = r {
                    on_pose(&node, &mut core, &out, Body::Tibia, msg);
                    staleness.as_mut().reset(check_staleness(&node, &out, &mut core));
                },
                _ = &mut staleness => staleness.as_mut().reset(check_staleness(&node, &out, &mut core)),
                _ = diag_timer.tick() => out.diagnostics(core.diagnostics(Instant::now())),
                Some(settings) = rx.recv() => {
                    let new_period = period(&settings);
                    let old_period = period(core.settings());
                    match core.reconfigure(settings).and_then(|_| core.urdf()) {
                        Ok(urdf) => {
                            out.description(urdf);
                            if new_period != old_period {
                                diag_timer = tokio::time::interval(new_period);
                            }
                            // tracking_timeout may have changed.
                            staleness.as_mut().reset(check_staleness(&node, &out, &mut core));
                        }
                        // Cannot happen: the parameter services validated the same settings.
                        Err(e) => tracing::error!("parameter change not applied: {e}"),
                    }
                },
            }
        }
    }

    // Stop the spinner first (it serves discovery and parameters), then the endpoints.
    node.stop_spinner();
    match tokio::time::timeout(Duration::from_secs(2), spin).await {
        Ok(Ok(Ok(()))) => {}
        Ok(Ok(Err(e))) => tracing::debug!("spinner ended with {e:?}"),
        Ok(Err(e)) => tracing::debug!("spinner task: {e}"),
        Err(_) => tracing::debug!("spinner did not stop within 2 s"),
    }
    use ros2_client::dds::rustdds::RTPSEntity;
    let participant = context.domain_participant();
    let (guid, participant_id) = (participant.guid().to_bytes(), participant.participant_id());
    drop(participant);
    drop(out);
    drop((angles_sub, states_sub, pelvis_sub, femur_sub, tibia_sub));
    drop(node);
    drop(context);
    // After the participant has stopped, so nothing re-announces it.
    super::goodbye::send(domain, participant_id, guid);
    Ok(())
}
