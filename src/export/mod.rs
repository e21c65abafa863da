//! Maps out of rowslam (DESIGN.md "Conventions"). Entry points: [`files`]
//! (stalks as CSV in local ENU and as GeoJSON in WGS84, the trajectory as TUM)
//! and `rerun_map` (the whole map as a rerun `.rrd`).

pub mod files;
#[cfg(feature = "rerun")]
pub mod rerun_map;

/// Why an export could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error("{0}")]
    Missing(String),
    #[error("rerun: {0}")]
    Rerun(String),
    #[error("{0}")]
    File(#[from] std::io::Error),
}
