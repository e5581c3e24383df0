//! `leg_dh node`: the ROS 2 node a manipulator stack runs beside the optical tracker.
//! Desired joint angles become foot targets (after the safety checks of [`commands`]),
//! tracked rigid bodies become live model-versus-measured errors (the measurement code
//! of the offline replay, see [`tracking`]), and the URDF goes out on
//! `/robot_description`.
//!
//! The node is a thin adapter: the handlers of [`io`] move messages between DDS
//! (ros2-client on tokio, endpoints made in [`endpoints`], the loop in [`ros`]) and the pure
//! modules, [`core::Core`] over the [`model::NodeModel`] and [`param_gate::ParamGate`],
//! which hold every rule and are tested without a network. docs/architecture.md maps them.

pub mod args;
pub mod command_clock;
pub mod commands;
pub mod core;
pub mod dds_watch;
pub mod diagnostics;
pub mod endpoints;
pub mod error;
pub mod io;
pub mod learning;
pub mod messages;
pub mod model;
pub mod motion_window;
pub mod param_gate;
pub mod publish;
pub mod ros;
pub mod target_writer;
pub mod throttle;
pub mod tracking;

pub use error::NodeError;
pub use ros::run;
