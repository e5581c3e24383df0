#![warn(missing_docs)]
//! leg_dh: the 9-DOF (10-link) Denavit–Hartenberg model of the human leg of
//! Strydom et al. (IEEE Access 2020), as stated in `docs/model.md`, for a ROS 2 stack.
//!
//! [`model`] is pure math; [`params`] reads the ROS 2 parameter file; [`urdf`] derives a
//! URDF from the same DH table so other tools see exactly the chain the model computes.
//! [`measure`] turns tracked rigid-body poses into measured angles and model errors;
//! [`node`] is the ROS 2 node; [`bag`], [`replay`], [`calibrate`] and [`sim`] read,
//! replay, learn from and synthesise tracking sessions; [`msgs`] are the ROS 2 messages
//! and [`cli`] the command-line front ends.

pub mod bag;
pub mod calibrate;
pub mod cli;
pub mod measure;
pub mod model;
pub mod msgs;
pub mod node;
pub mod params;
mod plot;
pub mod replay;
pub mod sim;
pub mod urdf;
