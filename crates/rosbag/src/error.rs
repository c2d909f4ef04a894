//! The crate's error type: every variant names the file and, where it
//! applies, the byte offset, topic, message or field, and says how to fix it.

/// Everything that can go wrong reading a robot log or writing what it holds.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// The operating system refused an operation.
    #[error("{file}: could not {op}: {source}")]
    Io {
        /// The path.
        file: String,
        /// What was attempted.
        op: &'static str,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The file or folder is none of the containers this crate reads.
    #[error(
        "{file}: not a ROS 1 bag, MCAP file or ROS 2 bag folder ({what}). Fix: give a .bag (format 2.0), a .mcap, or a rosbag2 folder with metadata.yaml and .db3 / .mcap files"
    )]
    UnknownContainer {
        /// The path.
        file: String,
        /// What was found instead.
        what: String,
    },
    /// The container is damaged at a byte offset (not merely cut short).
    #[error("{file}: byte {offset}: {message}")]
    Corrupt {
        /// The path.
        file: String,
        /// Byte offset in the file (or in a chunk, as the message says).
        offset: u64,
        /// What is wrong.
        message: String,
    },
    /// The log is cut short and the import was asked to refuse that
    /// ([`crate::import::OnCut::Fail`], the CLI's `--strict`).
    #[error(
        "{file}: cut short at byte {offset}: {what}. Nothing was written (--strict); without --strict the messages before the cut are imported with a warning"
    )]
    Truncated {
        /// The path.
        file: String,
        /// Where the data stops.
        offset: u64,
        /// What was cut.
        what: String,
    },
    /// A chunk's compression this build cannot decode.
    #[error(
        "{file}: byte {offset}: chunk compressed with '{compression}', which this build cannot decode (it reads: {supported}). Fix: {fix}"
    )]
    Compression {
        /// The path.
        file: String,
        /// Offset of the chunk record.
        offset: u64,
        /// The compression named by the chunk.
        compression: String,
        /// What this build reads.
        supported: String,
        /// How to get a build that reads it.
        fix: String,
    },
    /// A message could not be decoded as its type.
    #[error("{file}: topic '{topic}' ({type_name}), message {index}: {message}")]
    Decode {
        /// The path.
        file: String,
        /// The topic.
        topic: String,
        /// The message type.
        type_name: String,
        /// 0-based message index on the topic.
        index: u64,
        /// What is wrong (with the byte offset in the message).
        message: String,
    },
    /// A requested topic is not in the bag.
    #[error("{file}: no topic '{topic}'. The bag has:\n{listing}")]
    NoTopic {
        /// The path.
        file: String,
        /// The topic asked for.
        topic: String,
        /// Every topic with its type, one a line.
        listing: String,
    },
    /// A topic's type cannot be used for what it was asked for.
    #[error(
        "{file}: topic '{topic}' has type '{type_name}', which {purpose} cannot use. Supported: {supported}"
    )]
    UnsupportedType {
        /// The path.
        file: String,
        /// The topic.
        topic: String,
        /// Its type.
        type_name: String,
        /// What it was wanted for (`--pose-topic`, ...).
        purpose: &'static str,
        /// The types that work.
        supported: String,
    },
    /// A TF chain whose ends are not connected.
    #[error("{file}: no TF path from '{parent}' to '{child}'. The TF tree has:\n{tree}")]
    NoTfPath {
        /// The path.
        file: String,
        /// Start frame.
        parent: String,
        /// End frame.
        child: String,
        /// The links and which frames connect to which.
        tree: String,
    },
    /// A message definition that does not parse, or lacks a type it uses.
    #[error("{file}: topic '{topic}': message definition of '{type_name}': {message}")]
    Definition {
        /// The path.
        file: String,
        /// The topic.
        topic: String,
        /// The type.
        type_name: String,
        /// What is wrong.
        message: String,
    },
    /// A `--reads-map` field the message does not have, or of the wrong kind.
    #[error("{file}: topic '{topic}' ({type_name}): {message}. Fields of the message:\n{fields}")]
    Field {
        /// The path.
        file: String,
        /// The topic.
        topic: String,
        /// The type.
        type_name: String,
        /// What is wrong.
        message: String,
        /// Every field path with its type, one a line.
        fields: String,
    },
    /// A bad option value (e.g. a `--reads-map` that does not parse).
    #[error("{0}")]
    Usage(String),
    /// Writing the outputs failed.
    #[error(transparent)]
    Output(#[from] tagtwin_io::IoError),
}

impl BagError {
    /// An [`BagError::Io`] for `file`.
    pub fn io(file: impl Into<String>, op: &'static str, source: std::io::Error) -> Self {
        BagError::Io {
            file: file.into(),
            op,
            source,
        }
    }
}
