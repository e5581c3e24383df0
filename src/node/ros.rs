//! `leg_dh node`: start-up, the event loop and shutdown. The endpoints are made in
//! endpoints.rs, the handlers are in io.rs, and every decision is in the pure modules
//! they call; this file only orders them.

use std::pin::pin;
use std::time::Duration;

use futures::StreamExt;
use ros2_client::{rosout, NodeName, NodeOptions};
use tokio::signal::unix::{signal, Signal, SignalKind};

use super::args::RosArgs;
use super::core::Core;
use super::dds_watch::DdsWatch;
use super::endpoints::{
    self, another_node_named, farewell, new_context, ros, Endpoints, Inputs, Names, Services,
};
use super::io::{Command, Io, ParamRequest, Tick};
use super::model::NodeModel;
use super::param_gate::ParamGate;
use crate::measure::Body;
use crate::params::{self, NodeId, ParamError, Params, Settings};

/// Why the node did not start, or ended.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The command line is not valid `--ros-args`.
    #[error(transparent)]
    Args(#[from] super::args::ArgsError),
    /// A parameter (file, `-p`) is refused.
    #[error(transparent)]
    Params(#[from] ParamError),
    /// Two of the node's inputs and outputs resolve to one topic.
    #[error("topics collide: {0}")]
    Collision(String),
    /// A params file could not be read.
    #[error(transparent)]
    ParamsFile(#[from] crate::params::ConfigError),
    /// `ROS_DOMAIN_ID` is not a domain id.
    #[error("ROS_DOMAIN_ID '{0}' is not a domain id (0..=232)")]
    DomainId(String),
    /// ros2-client or DDS failed (creating the context, node, endpoints or runtime).
    #[error("ROS 2: {0}")]
    Ros(String),
    /// The model could not be built from the settings.
    #[error(transparent)]
    Build(#[from] super::model::BuildError),
    /// The DDS threads stopped while the node ran.
    #[error("{0}")]
    DdsLost(String),
    /// Another node of the same fully qualified name is already running.
    #[error("another node named {name} is running (DDS participant {participant}): two nodes of one name would each turn a command into a target and each apply a parameter set; stop it or give this one another name or namespace (-r __node:=NAME, -r __ns:=/NS)")]
    Duplicate {
        /// The node's fully qualified name.
        name: String,
        /// The DDS participant of the other node.
        participant: String,
    },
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

/// The signals that stop the node, registered once before the loop. A
/// `tokio::signal::ctrl_c()` future made anew in each `select!` turn only sees signals
/// delivered after it subscribes, and is dropped when another branch wins, so a SIGINT
/// could in principle fall between two turns. A hang-up (the operator's terminal closed)
/// and SIGUSR1 would otherwise end the process at once, without the farewell to peers;
/// the node has nothing to reload, so both stop it as SIGINT does.
struct Signals([(Signal, &'static str); 4]);

impl Signals {
    fn new() -> Result<Self, NodeError> {
        let on = |kind: SignalKind, name: &'static str| {
            signal(kind)
                .map(|s| (s, name))
                .map_err(|e| NodeError::Ros(format!("{name} handler: {e}")))
        };
        Ok(Self([
            on(SignalKind::interrupt(), "SIGINT")?,
            on(SignalKind::terminate(), "SIGTERM")?,
            on(SignalKind::hangup(), "SIGHUP")?,
            on(SignalKind::user_defined1(), "SIGUSR1")?,
        ]))
    }

    /// The name of the next signal.
    async fn recv(&mut self) -> &'static str {
        let [(a, na), (b, nb), (c, nc), (d, nd)] = &mut self.0;
        tokio::select! {
            _ = a.recv() => na,
            _ = b.recv() => nb,
            _ = c.recv() => nc,
            _ = d.recv() => nd,
        }
    }
}

/// A node that is up: its handlers, and what they borrow or the farewell needs.
struct Running {
    io: Io,
    context: ros2_client::Context,
    spin: tokio::task::JoinHandle<ros2_client::CreateResult<()>>,
    inputs: Inputs,
    services: Services,
}

async fn run_async(
    id: NodeId,
    names: Names,
    params: Params,
    settings: Settings,
) -> Result<(), NodeError> {
    let mut signals = Signals::new()?;
    let mut r = start(&id, names, params, settings).await?;
    serve(&mut r.io, &r.inputs, &r.services, &mut signals).await?;
    tracing::info!("at shutdown: {}", r.io.core.state.commands);
    farewell(
        r.io.node,
        r.context,
        r.spin,
        (r.services, r.io.out, r.inputs),
    )
    .await;
    Ok(())
}

/// The model built, the participant, the node and its endpoints up, the name checked
/// unique, and the first outputs published.
async fn start(
    id: &NodeId,
    names: Names,
    params: Params,
    settings: Settings,
) -> Result<Running, NodeError> {
    let model = NodeModel::new(&settings)?;
    let domain = endpoints::domain_id()?;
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
    let mut node = context
        .new_node(node_name, options)
        .map_err(ros("creating the node"))?;
    let (endpoints, out, services) = Endpoints::new(&context, &mut node, &names, &settings)?;
    let spin = tokio::spawn(node.spinner().map_err(ros("spinner"))?.spin());

    // One node per name, checked before anything is published.
    let wait = Duration::from_secs_f64(settings.node.startup_discovery_wait);
    if let Some(participant) = another_node_named(&mut node, &context, wait).await? {
        node.stop_spinner();
        return Err(NodeError::Duplicate {
            name: node.fully_qualified_name(),
            participant,
        });
    }
    let inputs = endpoints.inputs(&mut node)?;
    let up = format!(
        "leg_dh node {} up (domain {domain}): {} -> {}, tracking {} {} {}",
        id.fully_qualified(),
        names.angles,
        names.foot_target,
        names.pelvis,
        names.femur,
        names.tibia
    );
    let core = Core::with_model(settings, model, &id.name);
    let mut io = Io::new(node, core, out, ParamGate::new(params), names, dds_watch);
    io.start();
    tracing::info!("{up}");
    rosout!(io.node, ros2_client::ros2::LogLevel::Info, "leg_dh node up");
    Ok(Running {
        io,
        context,
        spin,
        inputs,
        services,
    })
}

/// Hands every event to its handler until a signal stops the node (`Ok`) or the DDS
/// threads are lost (`Err`).
async fn serve(
    io: &mut Io,
    i: &Inputs,
    s: &Services,
    signals: &mut Signals,
) -> Result<(), NodeError> {
    let mut angles = pin!(i.angles.async_stream());
    let mut states = pin!(i.states.async_stream());
    let mut pelvis = pin!(i.pelvis.async_stream());
    let mut femur = pin!(i.femur.async_stream());
    let mut tibia = pin!(i.tibia.async_stream());
    let mut get = pin!(s.get.receive_request_stream());
    let mut types = pin!(s.types.receive_request_stream());
    let mut set = pin!(s.set.receive_request_stream());
    let mut atomic = pin!(s.atomic.receive_request_stream());
    let mut list = pin!(s.list.receive_request_stream());
    let mut describe = pin!(s.describe.receive_request_stream());
    let mut apply = pin!(s.apply_calibration.receive_request_stream());
    loop {
        tokio::select! {
            why = signals.recv() => { tracing::info!("{why}: shutting down"); return Ok(()); }
            Some(r) = angles.next() => io.on_command(Command::Angles(t(r))),
            Some(r) = states.next() => io.on_command(Command::States(t(r))),
            Some(r) = pelvis.next() => io.on_pose(Body::Pelvis, t(r)),
            Some(r) = femur.next() => io.on_pose(Body::Femur, t(r)),
            Some(r) = tibia.next() => io.on_pose(Body::Tibia, t(r)),
            _ = io.timers.staleness.as_mut() => io.on_tick(Tick::Staleness)?,
            _ = io.timers.diagnostics.tick() => io.on_tick(Tick::Diagnostics)?,
            _ = io.timers.dds.tick() => io.on_tick(Tick::Dds)?,
            _ = io.timers.learn.tick() => io.on_tick(Tick::Learn)?,
            Some(Ok((id, _))) = apply.next() => io.on_apply_calibration(s, id).await,
            Some(Ok((id, r))) = get.next() => io.on_parameter_request(s, ParamRequest::Get(id, r)).await,
            Some(Ok((id, r))) = types.next() => io.on_parameter_request(s, ParamRequest::Types(id, r)).await,
            Some(Ok((id, r))) = list.next() => io.on_parameter_request(s, ParamRequest::List(id, r)).await,
            Some(Ok((id, r))) = describe.next() => io.on_parameter_request(s, ParamRequest::Describe(id, r)).await,
            Some(Ok((id, r))) = set.next() => io.on_parameter_request(s, ParamRequest::Set(id, r)).await,
            Some(Ok((id, r))) = atomic.next() => io.on_parameter_request(s, ParamRequest::Atomic(id, r)).await,
        }
    }
}

/// A sample without its DDS metadata.
fn t<M, I, E>(r: Result<(M, I), E>) -> Result<M, E> {
    r.map(|(m, _)| m)
}
