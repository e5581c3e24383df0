//! `leg_dh node --ros-args ...`: runs the ROS 2 node until SIGINT/SIGTERM.

use anyhow::Context;

pub fn run(args: &[String]) -> anyhow::Result<()> {
    crate::node::run(args).context("leg_dh node")
}
