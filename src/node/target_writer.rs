//! The foot-target writer, and its replacement when a subscriber wedges it.
//!
//! A Fast DDS reader that loses datagrams in a flood can wedge on a writer's repairs, and
//! stays wedged for every later writer of the topic while that writer is matched
//! (tests/harness/test_node_flood_wedge.py). A writer whose send window stays full is
//! therefore deleted and replaced ([`crate::node::core::Core::target_outcome`] decides
//! when): its SEDP dispose (which carries `PID_KEY_HASH`, see vendor/rustdds/PATCHES.md)
//! unmatches it at the reader. The farewell to peers at shutdown is the same dispose, for
//! every endpoint (`Endpoints::farewell` in endpoints.rs).

use ros2_client::dds::rustdds::Topic;
use ros2_client::qos::QosProfile;
use ros2_client::{rosout, Node, Publisher};

use super::error::{ros, NodeError};
use super::messages::PoseStamped;
use super::publish::send;

/// The foot-target writer.
pub struct TargetWriter {
    publisher: Publisher<PoseStamped>,
    /// A replacement writer: targets wait until a subscriber has matched it, since a
    /// sample written before that reaches nobody yet would become the step limit's
    /// reference.
    awaiting_match: bool,
    topic: Topic,
    qos: QosProfile,
}

impl TargetWriter {
    /// A writer of `topic` with `qos`.
    pub fn new(node: &mut Node, topic: Topic, qos: QosProfile) -> Result<Self, NodeError> {
        let publisher = node
            .create_publisher(&topic, Some(qos.clone()))
            .map_err(ros("foot-target publisher"))?;
        Ok(Self {
            publisher,
            awaiting_match: false,
            topic,
            qos,
        })
    }

    /// Publishes a target; `Err(why)` when it was not sent.
    pub fn send(&mut self, node: &Node, target: PoseStamped) -> Result<(), String> {
        if self.awaiting_match {
            if self.publisher.get_subscription_count(node) == 0 {
                return Err("no subscriber has matched the new writer yet".to_owned());
            }
            self.awaiting_match = false;
        }
        send(&self.publisher, target)
    }

    /// A new writer in place of this one, whose send window stayed full for `after_s`
    /// seconds. Whatever the old one still held unacknowledged is given up, as a
    /// keep-last writer would.
    pub fn replace(&mut self, node: &mut Node, resets: u64, after_s: f64) {
        match node.create_publisher(&self.topic, Some(self.qos.clone())) {
            Ok(publisher) => {
                drop(std::mem::replace(&mut self.publisher, publisher));
                self.awaiting_match = true;
                let why = format!(
                    "foot_target: send window full for {after_s:.1} s (a subscriber \
                     acknowledges nothing); replaced the writer ({resets} so far)"
                );
                tracing::warn!("{why}");
                rosout!(*node, ros2_client::ros2::LogLevel::Warn, "{}", why);
            }
            Err(e) => tracing::error!("foot_target: the writer could not be replaced: {e:?}"),
        }
    }
}
