//! Reading rowslam's versioned JSON files (graph, result, truth): every one opens
//! with `format` and `version`, checked before the body, so a file from a newer
//! rowslam says so rather than failing on a field this version does not know.

use std::path::Path;

use serde::de::DeserializeOwned;
use serde::Deserialize;

/// Why a versioned file could not be read. Messages name the file.
#[derive(Debug, thiserror::Error)]
pub enum VersionedError {
    #[error("{path}: cannot read: {error}")]
    Io { path: String, error: std::io::Error },
    #[error("{path}: not a {expected} file: {message}")]
    Parse {
        path: String,
        expected: &'static str,
        message: String,
    },
    #[error("{path}: format is '{found}', expected '{expected}'")]
    Format {
        path: String,
        expected: &'static str,
        found: String,
    },
    #[error("{path}: {format} version {found} is newer than this rowslam reads (up to {supported}); upgrade rowslam")]
    NewerVersion {
        path: String,
        format: &'static str,
        found: u32,
        supported: u32,
    },
}

/// Parses `text` (named `name` in messages) as a `format` file of at most `version`.
pub fn parse_versioned<T: DeserializeOwned>(
    text: &str,
    name: &str,
    format: &'static str,
    version: u32,
) -> Result<T, VersionedError> {
    #[derive(Deserialize)]
    struct Header {
        format: Option<String>,
        version: Option<u32>,
    }
    let parse = |message: String| VersionedError::Parse {
        path: name.into(),
        expected: format,
        message,
    };
    let header: Header = serde_json::from_str(text).map_err(|e| parse(e.to_string()))?;
    let found = header.format.unwrap_or_default();
    if found != format {
        return Err(VersionedError::Format {
            path: name.into(),
            expected: format,
            found,
        });
    }
    match header.version {
        Some(v) if v > version => Err(VersionedError::NewerVersion {
            path: name.into(),
            format,
            found: v,
            supported: version,
        }),
        Some(_) => serde_json::from_str(text).map_err(|e| parse(e.to_string())),
        None => Err(parse("missing 'version'".into())),
    }
}

/// Reads `path` as a `format` file of at most `version`.
pub fn read_versioned<T: DeserializeOwned>(
    path: &Path,
    format: &'static str,
    version: u32,
) -> Result<T, VersionedError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|error| VersionedError::Io {
        path: name.clone(),
        error,
    })?;
    parse_versioned(&text, &name, format, version)
}
