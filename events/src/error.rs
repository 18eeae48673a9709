use std::path::PathBuf;

/// A decoding failure, located in the file.
#[derive(Debug, thiserror::Error)]
#[error("{}: byte {offset}: {kind}", file.display())]
pub struct ReadError {
    pub file: PathBuf,
    /// Byte offset in the file where the problem starts.
    pub offset: u64,
    pub kind: ReadErrorKind,
}

#[derive(Debug, thiserror::Error)]
pub enum ReadErrorKind {
    #[error("cannot read: {0}")]
    Io(#[from] std::io::Error),
    #[error("truncated {what}: file ends {missing} byte(s) short")]
    Truncated { what: &'static str, missing: u64 },
    #[error("corrupt data: {0}")]
    Corrupt(String),
    #[error("unknown format: {0}")]
    UnknownFormat(String),
    #[error("unsupported: {0}")]
    Unsupported(String),
}

impl ReadError {
    pub(crate) fn new(file: &std::path::Path, offset: u64, kind: ReadErrorKind) -> Self {
        Self { file: file.to_path_buf(), offset, kind }
    }
}
