//! `SimError`: why a scenario could not be read, edited, validated or simulated.
//!
//! Every message names what was wrong: the file (or `--set` assignment), the dotted
//! key and the value or range expected.

use std::path::PathBuf;

/// A failure of the simulator or of its scenario handling.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("unknown preset `{name}` (known: {known})")]
    UnknownPreset { name: String, known: String },

    #[error("could not read scenario file {}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },

    #[error("{origin}: not valid TOML: {message}")]
    Parse { origin: String, message: String },

    #[error("{origin}: unknown key `{key}`")]
    UnknownKey { origin: String, key: String },

    #[error("{origin}: `{key}`: {message}")]
    BadValue {
        origin: String,
        key: String,
        message: String,
    },

    #[error("`{assignment}`: {message}")]
    Assignment { assignment: String, message: String },

    #[error("scenario parameter `{key}` = {value}: {expected}")]
    Invalid {
        key: String,
        value: String,
        expected: String,
    },

    #[error("simulated geometry failed: {0}")]
    Geometry(String),
}
