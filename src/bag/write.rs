//! Writing ROS 2 MCAP bags as rosbag2 does: profile `ros2`, one `ros2msg` schema per
//! type holding the full definition, `cdr` channels, chunked, with message and chunk
//! indexes, statistics and the summary (the `mcap` writer's defaults), so `ros2 bag play`,
//! Foxglove and `mcap-ros2-support` open the file.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

use mcap::records::MessageHeader;
use mcap::{WriteOptions, Writer};

use super::error::BagError;
use crate::msgs::{to_cdr_into, Definition, RosMessage};

/// The QoS rosbag2 (Humble) records for a reliable, volatile publisher, in the integer
/// form every rosbag2 release reads. Players use it to offer the same QoS.
const OFFERED_QOS_PROFILES: &str = "\
- history: 3
  depth: 0
  reliability: 1
  durability: 2
  deadline:
    sec: 2147483647
    nsec: 4294967295
  lifespan:
    sec: 2147483647
    nsec: 4294967295
  liveliness: 1
  liveliness_lease_duration:
    sec: 2147483647
    nsec: 4294967295
  avoid_ros_namespace_conventions: false";

/// A channel of the bag, typed by its message so a write cannot mix types.
#[derive(Debug)]
pub struct Topic<M> {
    channel_id: u16,
    _message: PhantomData<fn(&M)>,
}

impl<M> Clone for Topic<M> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<M> Copy for Topic<M> {}

/// An MCAP bag being written. The data go to `<path>.partial`, renamed to `path` by
/// [`BagWriter::finish`], so a run that fails half-way never leaves a complete-looking
/// bag behind.
pub struct BagWriter {
    inner: Writer<BufWriter<File>>,
    path: PathBuf,
    partial: PathBuf,
    schemas: HashMap<&'static str, u16>,
    topics: HashMap<String, u16>,
    sequences: HashMap<u16, u32>,
    scratch: Vec<u8>,
}

impl BagWriter {
    /// Starts a bag at `path` (an `.mcap` file), writing to `<path>.partial` until
    /// [`finish`](Self::finish); an existing `.partial` is overwritten.
    pub fn create(path: &Path) -> Result<Self, BagError> {
        let mut partial = path.as_os_str().to_owned();
        partial.push(".partial");
        let partial = PathBuf::from(partial);
        let file = File::create(&partial).map_err(|source| BagError::Io {
            path: partial.display().to_string(),
            source,
        })?;
        let inner = WriteOptions::new()
            .profile("ros2")
            .compression(None)
            .create(BufWriter::with_capacity(1 << 20, file))
            .map_err(|e| write_error(path, e))?;
        Ok(Self {
            inner,
            path: path.to_owned(),
            partial,
            schemas: HashMap::new(),
            topics: HashMap::new(),
            sequences: HashMap::new(),
            scratch: Vec::with_capacity(256),
        })
    }

    /// Declares `topic` with message type `M` (its schema is written once per type).
    pub fn add_topic<M: Definition>(&mut self, topic: &str) -> Result<Topic<M>, BagError> {
        if self.topics.contains_key(topic) {
            return Err(BagError::DuplicateTopic {
                topic: topic.to_owned(),
                path: self.path.display().to_string(),
            });
        }
        let schema_id = match self.schemas.get(M::TYPE_NAME) {
            Some(id) => *id,
            None => {
                let id = self
                    .inner
                    .add_schema(M::TYPE_NAME, "ros2msg", M::definition().as_bytes())
                    .map_err(|e| write_error(&self.path, e))?;
                self.schemas.insert(M::TYPE_NAME, id);
                id
            }
        };
        let metadata = BTreeMap::from([(
            "offered_qos_profiles".to_owned(),
            OFFERED_QOS_PROFILES.to_owned(),
        )]);
        let channel_id = self
            .inner
            .add_channel(schema_id, topic, "cdr", &metadata)
            .map_err(|e| write_error(&self.path, e))?;
        self.topics.insert(topic.to_owned(), channel_id);
        Ok(Topic {
            channel_id,
            _message: PhantomData,
        })
    }

    /// Writes one message; log time and publish time are both `log_time_ns`.
    pub fn write<M: RosMessage>(
        &mut self,
        topic: Topic<M>,
        log_time_ns: u64,
        message: &M,
    ) -> Result<(), BagError> {
        let mut bytes = std::mem::take(&mut self.scratch);
        to_cdr_into(message, &mut bytes).map_err(|e| BagError::Write {
            path: self.path.display().to_string(),
            detail: e.to_string(),
        })?;
        let sequence = self.sequences.entry(topic.channel_id).or_insert(0);
        let header = MessageHeader {
            channel_id: topic.channel_id,
            sequence: *sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        *sequence = sequence.wrapping_add(1);
        let result = self.inner.write_to_known_channel(&header, &bytes);
        self.scratch = bytes;
        result.map_err(|e| write_error(&self.path, e))
    }

    /// Writes the summary and footer, flushes, and moves the file to its final name.
    pub fn finish(mut self) -> Result<(), BagError> {
        self.inner
            .finish()
            .map_err(|e| write_error(&self.path, e))?;
        let mut out = self.inner.into_inner();
        let io = |source| BagError::Io {
            path: self.partial.display().to_string(),
            source,
        };
        out.flush().map_err(io)?;
        out.get_ref().sync_all().map_err(io)?;
        drop(out);
        std::fs::rename(&self.partial, &self.path).map_err(|source| BagError::Io {
            path: self.path.display().to_string(),
            source,
        })
    }
}

fn write_error(path: &Path, e: mcap::McapError) -> BagError {
    BagError::Write {
        path: path.display().to_string(),
        detail: e.to_string(),
    }
}
