//! ROS 2 bags: an MCAP file, or a rosbag2 folder (`metadata.yaml` and its
//! `relative_file_paths`, a split bag being several MCAP files), read with the
//! mcap crate (zstd and lz4 chunks), messages merged across files in log-time
//! order, the known message types decoded from CDR ([`cdr`]).
//!
//! A truncated or corrupt file is an error naming it, never a panic; a sqlite3
//! bag (`storage_identifier: sqlite3`) is refused by name.
//!
//! [`writer::BagWriter`] writes the same format (a rosbag2 folder with one
//! MCAP file, as ROS 2 Humble records it), with the message definitions of
//! [`schemas`] and the encoders of [`cdr`].

pub mod cdr;
pub mod image;
mod mcap_write;
pub mod schemas;
pub mod stream;
pub mod writer;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Why a bag could not be read.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    #[error("{path}: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{path}: not a readable MCAP file: {message}")]
    Mcap { path: PathBuf, message: String },
    #[error("{path}: {message}")]
    Metadata { path: PathBuf, message: String },
    /// A bag could not be written as asked (unknown type, bad topic name, a
    /// folder that is not a bag in the way).
    #[error("{path}: {message}")]
    Write { path: PathBuf, message: String },
    #[error("{path}: topic {topic} ({type_name}), message at {log_time} ns: {error}")]
    Decode {
        path: PathBuf,
        topic: String,
        type_name: String,
        log_time: u64,
        error: cdr::CdrError,
    },
}

/// One message as stored.
#[derive(Clone, Debug)]
pub struct BagMessage {
    pub topic: String,
    /// ROS 2 type name, `pkg/msg/Type` (empty without a schema).
    pub type_name: String,
    pub encoding: String,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
    /// The file it came from.
    pub file: usize,
}

/// Per-topic summary.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct TopicInfo {
    pub type_name: String,
    pub encoding: String,
    pub count: usize,
}

/// A whole bag in memory (field runs are at most a few GB; the messages are
/// kept as stored, decoding happens on demand).
#[derive(Debug)]
pub struct Bag {
    pub files: Vec<PathBuf>,
    pub messages: Vec<BagMessage>,
}

/// The storage files a rosbag2 `metadata.yaml` lists, in order. Only the two
/// keys needed are read (`storage_identifier`, `relative_file_paths`), so no
/// YAML library is pulled in for them.
fn metadata_files(path: &Path) -> Result<Vec<PathBuf>, BagError> {
    let text = std::fs::read_to_string(path).map_err(|error| BagError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    let bad = |message: String| BagError::Metadata {
        path: path.to_path_buf(),
        message,
    };
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut files = Vec::new();
    let mut in_list = false;
    for line in text.lines() {
        let trimmed = line.trim();
        if let Some(storage) = trimmed.strip_prefix("storage_identifier:") {
            let storage = storage.trim();
            if storage != "mcap" {
                return Err(bad(format!(
                    "storage '{storage}' is not supported (only mcap; convert with `ros2 bag convert`)"
                )));
            }
        }
        if trimmed == "relative_file_paths:" {
            in_list = true;
            continue;
        }
        if in_list {
            match trimmed.strip_prefix("- ") {
                Some(name) => files.push(dir.join(name.trim().trim_matches(['\'', '"']))),
                None => in_list = false,
            }
        }
    }
    if files.is_empty() {
        return Err(bad("lists no relative_file_paths".into()));
    }
    Ok(files)
}

/// The storage files of a bag: an `.mcap` file itself, a rosbag2 folder's (by
/// its `metadata.yaml`, or its `.mcap` files in name order without one), or
/// those a `metadata.yaml` lists.
pub(crate) fn bag_files(path: &Path) -> Result<Vec<PathBuf>, BagError> {
    if path.is_dir() {
        let meta = path.join("metadata.yaml");
        if meta.exists() {
            return metadata_files(&meta);
        }
        let mut mcaps: Vec<PathBuf> = std::fs::read_dir(path)
            .map_err(|error| BagError::Io {
                path: path.to_path_buf(),
                error,
            })?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
            .collect();
        mcaps.sort();
        if mcaps.is_empty() {
            return Err(BagError::Metadata {
                path: path.to_path_buf(),
                message: "no metadata.yaml and no .mcap file in the folder".into(),
            });
        }
        Ok(mcaps)
    } else if path.file_name().is_some_and(|n| n == "metadata.yaml") {
        metadata_files(path)
    } else {
        Ok(vec![path.to_path_buf()])
    }
}

impl Bag {
    /// Opens an `.mcap` file, or a rosbag2 folder (or its `metadata.yaml`), and
    /// reads every message; a file that ends early or is corrupt is an error
    /// naming it ([`stream::BagStream`] reads such a bag up to where it stops).
    pub fn open(path: &Path) -> Result<Bag, BagError> {
        let mut stream = stream::BagStream::open(path)?;
        let messages: Vec<BagMessage> = stream.by_ref().collect();
        if let Some(stop) = stream.stops().first() {
            return Err(BagError::Mcap {
                path: stop.path.clone(),
                message: stop.message.clone(),
            });
        }
        Ok(Bag {
            files: stream.files,
            messages,
        })
    }

    pub fn topics(&self) -> BTreeMap<String, TopicInfo> {
        let mut out: BTreeMap<String, TopicInfo> = BTreeMap::new();
        for m in &self.messages {
            out.entry(m.topic.clone())
                .or_insert_with(|| TopicInfo {
                    type_name: m.type_name.clone(),
                    encoding: m.encoding.clone(),
                    count: 0,
                })
                .count += 1;
        }
        out
    }

    /// Decodes message `m` if its type is known (`None` if not); a CDR error
    /// names the file, topic, type and stamp.
    pub fn decode(&self, m: &BagMessage) -> Option<Result<cdr::Decoded, BagError>> {
        if m.encoding != "cdr" {
            return None;
        }
        cdr::decode(&m.type_name, &m.data).map(|r| {
            r.map_err(|error| BagError::Decode {
                path: self.files[m.file].clone(),
                topic: m.topic.clone(),
                type_name: m.type_name.clone(),
                log_time: m.log_time,
                error,
            })
        })
    }
}
