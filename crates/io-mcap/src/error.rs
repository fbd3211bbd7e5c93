//! The one error type of the run output: what went wrong, with the file or the item concerned.

use std::path::PathBuf;

/// An error while writing or reading a run's output file.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// An operating-system I/O error on the file (create, read, write, flush).
    #[error("{}: {action}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What was being done (`creating`, `reading`, …).
        action: &'static str,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The MCAP library refused a record (write side) or the file's structure (read side).
    #[error("{}: MCAP: {reason}", path.display())]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The MCAP library's message.
        reason: String,
    },
    /// Data handed to the writer that cannot be stored as given (mismatched array lengths, a
    /// bond index out of range, an id too large for an exact `f64`, a reserved metadata key).
    #[error("invalid {what}: {reason}")]
    Invalid {
        /// The item concerned (`sphere frame at step 12`, `run metadata`, …).
        what: String,
        /// Why it cannot be written.
        reason: String,
    },
    /// The file is readable MCAP but its content is not what this crate writes.
    #[error("{}: not a rodflow run file: {reason}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What was found instead of what was expected.
        reason: String,
    },
    /// The background writer thread stopped without a result (it panicked).
    #[error("{}: the writer thread stopped: {reason}", path.display())]
    WriterThread {
        /// The file.
        path: PathBuf,
        /// What is known of the cause.
        reason: String,
    },
}

impl OutputError {
    /// An [`OutputError::Invalid`] from anything printable.
    pub(crate) fn invalid(what: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Invalid {
            what: what.into(),
            reason: reason.into(),
        }
    }

    /// An [`OutputError::Format`] for `path`.
    pub(crate) fn format(path: &std::path::Path, reason: impl Into<String>) -> Self {
        Self::Format {
            path: path.to_path_buf(),
            reason: reason.into(),
        }
    }

    /// An [`OutputError::Mcap`] for `path`.
    pub(crate) fn mcap(path: &std::path::Path, err: impl std::fmt::Display) -> Self {
        Self::Mcap {
            path: path.to_path_buf(),
            reason: err.to_string(),
        }
    }
}
