//! Publishing that never waits: a sample DDS refuses is dropped and counted, and a run of
//! refusals is logged where it starts and where it ends.

use std::time::Instant;

use ros2_client::{rosout, Node, Publisher, WriteError};
use serde::Serialize;

use super::diagnostics::{SendChange, SendStats};

/// Publishes; `Err(why)` when DDS refused the sample (it is then dropped).
pub fn send<M: Serialize>(p: &Publisher<M>, m: M) -> Result<(), String> {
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
pub fn logged(
    node: Option<&Node>,
    stats: &mut SendStats,
    topic: &str,
    r: Result<(), String>,
) -> bool {
    let change = stats.record(r.is_ok(), Instant::now());
    log_change(node, topic, change, r.err().as_deref());
    change.changed()
}

/// The log lines of a change in an output's state (see [`SendChange`]).
pub fn log_change(node: Option<&Node>, topic: &str, change: SendChange, why: Option<&str>) {
    match change {
        SendChange::None => {}
        SendChange::Recovered(n) => tracing::info!("{topic} sending again after {n} not sent"),
        SendChange::StartedFailing => {
            let why = why.unwrap_or("not sent");
            tracing::warn!("{topic} not sent: {why} (counted on /diagnostics until it recovers)");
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
    }
}
