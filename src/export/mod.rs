//! Maps out of rowslam (DESIGN.md "Conventions"): stalks as CSV in local ENU and
//! as GeoJSON in WGS84, the trajectory as TUM, the whole map as a rerun `.rrd`.

pub mod files;
#[cfg(feature = "rerun")]
pub mod rerun_map;

/// Why an export could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error("{0}")]
    Missing(String),
    #[error("{path}: {error}")]
    Io {
        path: std::path::PathBuf,
        error: std::io::Error,
    },
    #[error("rerun: {0}")]
    Rerun(String),
}
