//! The tracked rigid-body streams of a session: three `PoseStamped` topics.

use std::path::Path;

use super::error::BagError;
use super::read::read_topics;
use crate::msgs::PoseStamped;
use crate::params::TrackingConfig;

/// The topics of the pelvis (RB1), femur (RB2) and tibia (RB3) rigid bodies.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TrackingTopics {
    /// The pelvis body's (RB1) `PoseStamped` topic.
    pub pelvis: String,
    /// The femur body's (RB2) `PoseStamped` topic.
    pub femur: String,
    /// The tibia body's (RB3) `PoseStamped` topic.
    pub tibia: String,
}

impl TrackingConfig {
    /// The topics as a bag recorded in the root namespace names them.
    pub fn bag_topics(&self) -> TrackingTopics {
        let absolute = |t: &str| {
            if t.starts_with('/') {
                t.to_owned()
            } else {
                format!("/{t}")
            }
        };
        TrackingTopics {
            pelvis: absolute(&self.pelvis_topic),
            femur: absolute(&self.femur_topic),
            tibia: absolute(&self.tibia_topic),
        }
    }
}

/// One tracked pose as recorded.
#[derive(Debug, Clone, PartialEq)]
pub struct TimedPose {
    /// When the recorder logged it (ns since the epoch).
    pub log_time_ns: u64,
    /// The message's header stamp (ns since the epoch): when the tracker measured it.
    pub stamp_ns: i64,
    /// The header's frame: the tracker frame the pose is stated in.
    pub frame_id: String,
    /// Metres, in `frame_id`.
    pub position: [f64; 3],
    /// Quaternion x, y, z, w, as in the message (not normalised here).
    pub orientation: [f64; 4],
}

/// Every pose of each body, sorted by log time.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrackingStreams {
    /// The pelvis body's (RB1) poses.
    pub pelvis: Vec<TimedPose>,
    /// The femur body's (RB2) poses.
    pub femur: Vec<TimedPose>,
    /// The tibia body's (RB3) poses.
    pub tibia: Vec<TimedPose>,
}

/// Reads the three tracking topics of a `.mcap` file or rosbag2 directory in one pass.
/// A missing topic, a topic of another type, or a damaged file is an error (see
/// [`crate::bag::read`]); nothing partial is returned.
pub fn read_tracking(path: &Path, topics: &TrackingTopics) -> Result<TrackingStreams, BagError> {
    let names = [
        topics.pelvis.as_str(),
        topics.femur.as_str(),
        topics.tibia.as_str(),
    ];
    let mut streams = read_topics::<PoseStamped>(path, &names)?
        .into_iter()
        .map(|messages| {
            messages
                .into_iter()
                .map(|m| TimedPose {
                    log_time_ns: m.log_time_ns,
                    stamp_ns: m.message.header.stamp_ns(),
                    position: m.message.position(),
                    orientation: m.message.orientation(),
                    frame_id: m.message.header.frame_id,
                })
                .collect::<Vec<_>>()
        });
    let mut next = || streams.next().unwrap_or_default();
    Ok(TrackingStreams {
        pelvis: next(),
        femur: next(),
        tibia: next(),
    })
}
