//! Reading an MCAP bag: the whole file under a byte limit, every message in file order, and
//! the payloads of the topics asked for, with one-line errors that name the bag and topic.

use crate::cdr;
use crate::error::{BagError, BagErrorKind};
use crate::messages::RosMessage;
use crate::write::MESSAGE_ENCODING;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One recorded message of a kept topic.
#[derive(Clone, Debug)]
pub struct Recorded {
    /// Receive time, nanoseconds.
    pub log_time: u64,
    /// Payload: CDR encapsulation header + body.
    pub data: Vec<u8>,
}

/// A topic of the bag as its channels declare it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TopicInfo {
    pub topic: String,
    /// Schema name, e.g. `sensor_msgs/msg/Image` (empty for a schemaless channel).
    pub type_name: String,
    /// Channel message encoding (`cdr` for ROS 2).
    pub encoding: String,
    pub count: usize,
}

/// A bag read into memory: its topics and the messages of the kept ones.
#[derive(Debug)]
pub struct InputBag {
    pub path: PathBuf,
    pub topics: Vec<TopicInfo>,
    kept: BTreeMap<String, Vec<Recorded>>,
}

const MAGIC: &[u8] = b"\x89MCAP0\r\n";

impl InputBag {
    /// Reads `path` (at most `limit` bytes) keeping the messages of `keep` topics.
    pub fn open(path: &Path, limit: u64, keep: &[&str]) -> Result<InputBag, BagError> {
        let name = path.display();
        let bytes = regolith_io::bounded::read_capped(path, limit, "bag").map_err(|e| {
            let kind = match e.kind {
                regolith_io::FileErrorKind::TooLarge => BagErrorKind::TooLarge,
                _ => BagErrorKind::Io,
            };
            BagError::new(kind, e.to_string())
        })?;
        if !bytes.starts_with(MAGIC) {
            return Err(BagError::new(
                BagErrorKind::Malformed,
                format!("{name}: not an MCAP bag (no MCAP magic at the start)"),
            ));
        }
        let stream = mcap::MessageStream::new(&bytes).map_err(|e| {
            BagError::new(
                BagErrorKind::Malformed,
                format!("{name}: not a readable MCAP bag: {e}"),
            )
        })?;
        let mut topics: Vec<TopicInfo> = Vec::new();
        let mut kept: BTreeMap<String, Vec<Recorded>> = BTreeMap::new();
        for (count, item) in stream.enumerate() {
            let msg = match item {
                Ok(m) => m,
                Err(e) => {
                    let truncated = matches!(
                        e,
                        mcap::McapError::UnexpectedEof
                            | mcap::McapError::UnexpectedEoc
                            | mcap::McapError::BadFooter
                            | mcap::McapError::BadMagic
                    );
                    return Err(if truncated {
                        BagError::new(
                            BagErrorKind::Truncated,
                            format!(
                                "{name}: truncated bag: the file ends in the middle of its data \
                                 after {count} complete messages ({e}); a recording cut off \
                                 before its summary can be repaired with `mcap recover`"
                            ),
                        )
                    } else {
                        BagError::new(
                            BagErrorKind::Malformed,
                            format!("{name}: malformed MCAP bag after {count} messages: {e}"),
                        )
                    });
                }
            };
            let ch = &msg.channel;
            let type_name = ch
                .schema
                .as_ref()
                .map(|s| s.name.clone())
                .unwrap_or_default();
            match topics.iter_mut().find(|t| t.topic == ch.topic) {
                Some(t) => t.count += 1,
                None => topics.push(TopicInfo {
                    topic: ch.topic.clone(),
                    type_name,
                    encoding: ch.message_encoding.clone(),
                    count: 1,
                }),
            }
            if keep.contains(&ch.topic.as_str()) {
                kept.entry(ch.topic.clone()).or_default().push(Recorded {
                    log_time: msg.log_time,
                    data: msg.data.into_owned(),
                });
            }
        }
        topics.sort_by(|a, b| a.topic.cmp(&b.topic));
        Ok(InputBag {
            path: path.to_path_buf(),
            topics,
            kept,
        })
    }

    /// "/a (pkg/msg/A, 3 messages), /b (...)" for error lines.
    pub fn topic_list(&self) -> String {
        if self.topics.is_empty() {
            return "none".to_string();
        }
        self.topics
            .iter()
            .map(|t| format!("{} ({}, {} messages)", t.topic, t.type_name, t.count))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Whether the bag has messages on `topic`.
    pub fn has_topic(&self, topic: &str) -> bool {
        self.topics.iter().any(|t| t.topic == topic)
    }

    /// The decoded messages of `topic` with their log times, after checking that the topic
    /// exists, carries `T` and is CDR.
    pub fn messages<T: RosMessage>(
        &self,
        topic: &str,
        role: &str,
    ) -> Result<Vec<(u64, T)>, BagError> {
        let name = self.path.display();
        let Some(info) = self.topics.iter().find(|t| t.topic == topic) else {
            return Err(BagError::new(
                BagErrorKind::MissingTopic,
                format!(
                    "{name}: missing topic {topic} ({role}); the bag has: {}",
                    self.topic_list()
                ),
            ));
        };
        if info.encoding != MESSAGE_ENCODING {
            return Err(BagError::new(
                BagErrorKind::UnknownEncoding,
                format!(
                    "{name}: topic {topic} has unknown message encoding '{}' (only {MESSAGE_ENCODING} is read)",
                    info.encoding
                ),
            ));
        }
        if info.type_name != T::TYPE_NAME {
            return Err(BagError::new(
                BagErrorKind::WrongType,
                format!(
                    "{name}: topic {topic} ({role}) carries '{}', expected {}",
                    info.type_name,
                    T::TYPE_NAME
                ),
            ));
        }
        let recorded = self.kept.get(topic).map(Vec::as_slice).unwrap_or(&[]);
        recorded
            .iter()
            .enumerate()
            .map(|(i, r)| {
                cdr::decode::<T>(&r.data)
                    .map(|m| (r.log_time, m))
                    .map_err(|e| {
                        BagError::new(
                            BagErrorKind::Malformed,
                            format!("{name}: topic {topic}, message {i}: {e}"),
                        )
                    })
            })
            .collect()
    }
}
