//! File formats: the graph file ([`GraphFile`], its records turned into factors
//! by [`record_factor`]), g2o pose graphs, BAL problems, versioned JSON files.

pub mod bal;
pub mod g2o;
pub mod graph_file;
pub mod pose_record;
pub mod record_factor;
pub mod versioned;

pub use graph_file::{FactorRecord, GraphFile, GraphFileError, GraphSelection, Measurement};
pub use pose_record::PoseRecord;
pub use versioned::{parse_versioned, read_versioned, VersionedError};

use std::io::Write;
use std::path::{Path, PathBuf};

/// Why a text file (g2o, BAL, TUM) could not be read: the file, and the line
/// when the fault is in its content.
#[derive(Debug, thiserror::Error)]
pub enum TextFileError {
    #[error("{path}: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{path}:{line}: {message}")]
    Parse {
        path: PathBuf,
        line: usize,
        message: String,
    },
}

impl TextFileError {
    pub fn parse(path: &Path, line: usize, message: impl Into<String>) -> Self {
        TextFileError::Parse {
            path: path.to_path_buf(),
            line,
            message: message.into(),
        }
    }

    pub fn io(path: &Path, error: std::io::Error) -> Self {
        TextFileError::Io {
            path: path.to_path_buf(),
            error,
        }
    }

    /// The whole file as text, or an error naming it.
    pub fn read(path: &Path) -> Result<String, Self> {
        std::fs::read_to_string(path).map_err(|e| Self::io(path, e))
    }
}

/// Writes `contents` to `path` through a temporary file in the same folder and a
/// rename, so a failure half-way never leaves a truncated file where the user's was.
pub fn write_atomically(path: &Path, contents: &[u8]) -> std::io::Result<()> {
    replace_atomically(path, |tmp| {
        let mut f = std::fs::File::create(tmp)?;
        f.write_all(contents)?;
        f.sync_all()
    })
}

/// Moves the finished folder `staged` to `target`. An existing `target` is first
/// moved aside and removed only once the new one is in place (put back if the
/// move fails), so at no moment is there a half-written `target`.
pub fn replace_dir(staged: &Path, target: &Path) -> std::io::Result<()> {
    if !target.exists() {
        std::fs::rename(staged, target)?;
        if let Some(parent) = target.parent().filter(|p| !p.as_os_str().is_empty()) {
            let _ = std::fs::File::open(parent).and_then(|d| d.sync_all());
        }
        return Ok(());
    }
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let aside = target.with_file_name(format!(".{name}.old-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&aside);
    std::fs::rename(target, &aside)?;
    if let Err(e) = std::fs::rename(staged, target) {
        let _ = std::fs::rename(&aside, target);
        return Err(e);
    }
    if let Some(parent) = target.parent().filter(|p| !p.as_os_str().is_empty()) {
        // Make the renames durable (best effort: not every filesystem can).
        let _ = std::fs::File::open(parent).and_then(|d| d.sync_all());
    }
    if aside.is_dir() {
        std::fs::remove_dir_all(&aside)
    } else {
        std::fs::remove_file(&aside)
    }
}

/// Lets `write` fill a temporary file beside `path` (same extension, so writers
/// that go by it still work), then renames it over `path`; on any error the
/// temporary file is removed and `path` is left as it was.
pub fn replace_atomically<E: From<std::io::Error>>(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), E>,
) -> Result<(), E> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or_else(|| Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let extension = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp{}{extension}", std::process::id()));
    let result = write(&tmp).and_then(|()| std::fs::rename(&tmp, path).map_err(E::from));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}
