//! File formats: g2o pose graphs, the graph file, versioned JSON files.

pub mod bal;
pub mod g2o;
pub mod graph_file;
pub mod pose_record;
pub mod versioned;

pub use graph_file::{FactorRecord, GraphFile, GraphFileError, GraphSelection, Measurement};
pub use pose_record::PoseRecord;
pub use versioned::{parse_versioned, read_versioned, VersionedError};

use std::io::Write;
use std::path::Path;

/// Writes `contents` to `path` through a temporary file in the same folder and a
/// rename, so a failure half-way never leaves a truncated file where the user's was.
pub fn write_atomically(path: &Path, contents: &[u8]) -> std::io::Result<()> {
    replace_atomically(path, |tmp| {
        let mut f = std::fs::File::create(tmp)?;
        f.write_all(contents)?;
        f.sync_all()
    })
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
