//! The one error type of the bag path: a kind for callers and tests, and one line for a person
//! that names the bag, the topic or the frame.

use std::fmt;

/// What went wrong, for callers that react differently to each.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BagErrorKind {
    /// The bag cannot be opened or read, or the output cannot be written.
    Io,
    /// Over the size limit.
    TooLarge,
    /// Not an MCAP file, or a record is malformed.
    Malformed,
    /// The file ends in the middle of the data (a recording that was cut off).
    Truncated,
    /// A requested topic is not in the bag.
    MissingTopic,
    /// A topic has another message type than the one asked for.
    WrongType,
    /// A channel's message encoding or an image encoding is not supported.
    UnknownEncoding,
    /// An image whose size disagrees with its step, data, camera_info or its partner.
    WrongSize,
    /// No usable sensor_msgs/CameraInfo.
    NoCameraInfo,
    /// No camera -> base_link transform.
    NoTransform,
    /// No RGB frame found a depth partner within the slop.
    NoPairs,
    /// The frame callback (the pipeline) failed.
    Process,
}

/// A bag error: its kind and one line saying what and where.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BagError {
    pub kind: BagErrorKind,
    pub line: String,
}

impl BagError {
    /// An error whose line is `line` with control characters escaped: topic, type, encoding and
    /// frame names come from the file and must not break the one-line rule.
    pub fn new(kind: BagErrorKind, line: impl Into<String>) -> BagError {
        let line: String = line.into();
        let line = if line.chars().any(char::is_control) {
            line.chars()
                .map(|c| {
                    if c.is_control() {
                        c.escape_default().to_string()
                    } else {
                        c.to_string()
                    }
                })
                .collect()
        } else {
            line
        };
        BagError { kind, line }
    }
}

impl fmt::Display for BagError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.line)
    }
}

impl std::error::Error for BagError {}
