//! Writing a rosbag2-compatible MCAP file: profile `ros2`, `ros2msg` schemas, `cdr` messages,
//! zstd chunks with chunk and message indexes, a Statistics record and the summary (what
//! `ros2 bag play`, `ros2 bag info`, Foxglove and Python `rosbags` read), and each channel's
//! `offered_qos_profiles`.
//!
//! The output is one `.mcap` file, not a bag folder with `metadata.yaml`: rosbag2's MCAP
//! storage plugin builds the bag metadata from the file's summary (`ros2 bag play OUT.mcap`),
//! and `rosbags` reads a bare `.mcap` too. The file is written through regolith-io's atomic
//! writer, so a failed run leaves no bag (or the previous one) under the name.

use crate::cdr;
use crate::error::{BagError, BagErrorKind};
use crate::messages::RosMessage;
use crate::qos::{offered_qos_profiles, Durability};
use crate::schema::{full_text, SCHEMA_ENCODING};
use std::collections::{BTreeMap, HashMap};
use std::io::{Seek, Write};
use std::path::Path;

/// The MCAP profile of ROS 2 bags.
pub const PROFILE: &str = "ros2";
/// The channel message encoding of ROS 2 bags.
pub const MESSAGE_ENCODING: &str = "cdr";
/// Depth of the keep-last QoS recorded for each channel.
const QOS_DEPTH: u32 = 10;

/// A channel of a [`BagWriter`], typed by its message.
#[derive(Debug)]
pub struct Channel<T> {
    id: u16,
    _ty: std::marker::PhantomData<fn(T)>,
}

// Manual impls: a derive would require `T: Copy`.
impl<T> Clone for Channel<T> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<T> Copy for Channel<T> {}

/// An MCAP writer with the ROS 2 conventions.
pub struct BagWriter<W: Write + Seek> {
    inner: mcap::Writer<W>,
    schemas: HashMap<&'static str, u16>,
    sequences: HashMap<u16, u32>,
}

fn mcap_err(what: &str, e: mcap::McapError) -> BagError {
    BagError::new(BagErrorKind::Io, format!("{what}: {e}"))
}

impl<W: Write + Seek> BagWriter<W> {
    /// Starts a bag on `w`.
    pub fn new(w: W) -> Result<BagWriter<W>, BagError> {
        let inner = mcap::WriteOptions::new()
            .profile(PROFILE)
            .library(concat!("regolith-bag ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .create(w)
            .map_err(|e| mcap_err("cannot start the MCAP file", e))?;
        Ok(BagWriter {
            inner,
            schemas: HashMap::new(),
            sequences: HashMap::new(),
        })
    }

    /// Adds `topic` carrying `T`, recorded as offered with `durability`.
    pub fn add_topic<T: RosMessage>(
        &mut self,
        topic: &str,
        durability: Durability,
    ) -> Result<Channel<T>, BagError> {
        let schema_id = match self.schemas.get(T::TYPE_NAME) {
            Some(&id) => id,
            None => {
                let text = full_text(T::TYPE_NAME).ok_or_else(|| {
                    BagError::new(
                        BagErrorKind::Malformed,
                        format!("no message definition for {}", T::TYPE_NAME),
                    )
                })?;
                let id = self
                    .inner
                    .add_schema(T::TYPE_NAME, SCHEMA_ENCODING, text.as_bytes())
                    .map_err(|e| mcap_err("cannot add a schema", e))?;
                self.schemas.insert(T::TYPE_NAME, id);
                id
            }
        };
        let mut metadata = BTreeMap::new();
        metadata.insert(
            "offered_qos_profiles".to_string(),
            offered_qos_profiles(QOS_DEPTH, durability),
        );
        let id = self
            .inner
            .add_channel(schema_id, topic, MESSAGE_ENCODING, &metadata)
            .map_err(|e| mcap_err(&format!("cannot add topic {topic}"), e))?;
        Ok(Channel {
            id,
            _ty: std::marker::PhantomData,
        })
    }

    /// Writes `msg` on `channel`, received (log time) and published at `time_ns`.
    pub fn write<T: RosMessage>(
        &mut self,
        channel: Channel<T>,
        time_ns: u64,
        msg: &T,
    ) -> Result<(), BagError> {
        let payload = cdr::encode(msg).map_err(|e| BagError::new(BagErrorKind::Malformed, e))?;
        let seq = self.sequences.entry(channel.id).or_insert(0);
        let header = mcap::records::MessageHeader {
            channel_id: channel.id,
            sequence: *seq,
            log_time: time_ns,
            publish_time: time_ns,
        };
        *seq = seq.wrapping_add(1);
        self.inner
            .write_to_known_channel(&header, &payload)
            .map_err(|e| mcap_err(&format!("cannot write a {} message", T::TYPE_NAME), e))
    }

    /// Writes the last chunk, the summary (schemas, channels, Statistics, chunk indexes) and
    /// the footer.
    pub fn finish(mut self) -> Result<(), BagError> {
        self.inner
            .finish()
            .map(|_| ())
            .map_err(|e| mcap_err("cannot finish the MCAP file", e))
    }
}

/// Writes the bag `path` atomically: `fill` gets the writer; the file appears under `path`
/// only if `fill` and finishing succeed.
pub fn write_bag_atomic<F>(path: &Path, fill: F) -> Result<(), BagError>
where
    F: FnOnce(&mut BagWriter<&mut std::io::BufWriter<std::fs::File>>) -> Result<(), BagError>,
{
    let mut failure: Option<BagError> = None;
    let written = regolith_io::atomic::write_atomic(path, |out| {
        let result = (|| {
            let mut writer = BagWriter::new(&mut *out)?;
            fill(&mut writer)?;
            writer.finish()
        })();
        result.map_err(|e| {
            let file_error = regolith_io::FileError::new(path, e.line.clone());
            failure = Some(e);
            file_error
        })
    });
    match (written, failure) {
        (Ok(()), _) => Ok(()),
        (Err(_), Some(e)) => Err(e),
        (Err(e), None) => Err(BagError::new(BagErrorKind::Io, e.to_string())),
    }
}
