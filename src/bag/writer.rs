//! Writes a rosbag2 folder as ROS 2 Humble's `ros2 bag record -s mcap` leaves
//! it: `bag_0.mcap` (profile `ros2`, zstd chunks, schemas `ros2msg`, messages
//! `cdr`, each channel's `offered_qos_profiles`) and `metadata.yaml`
//! (`rosbag2_bagfile_information` version 5, Humble's), every number derived
//! from the messages written, so the same messages give the same bytes.
//!
//! A run killed half-way must neither leave a bag that looks complete nor lose
//! the bag it was replacing: everything is written into the sibling folder
//! `<dir>.partial`, and only after `metadata.yaml` is on disk is the old `<dir>`
//! (if any) moved to `<dir>.old`, `<dir>.partial` renamed to `<dir>` and the old
//! one removed. Sources: ros2/rosbag2 (humble) `rosbag2_storage/src/
//! rosbag2_storage/yaml.hpp` (the metadata layout and its version), and
//! `rosbag2_storage_mcap/src/mcap_storage.cpp` (channel metadata, profile).
//!
//! ```
//! use rowslam::bag::{cdr, writer::BagWriter, Bag};
//! let dir = std::env::temp_dir().join(format!("rowslam-doc-bag-{}", std::process::id()));
//! let mut bag = BagWriter::create(&dir)?;
//! let chatter = bag.add_topic("/chatter", "std_msgs/msg/String")?;
//! bag.write(chatter, 1_000, &cdr::encode_string("hello"))?;
//! bag.finish()?;
//! assert_eq!(Bag::open(&dir)?.messages.len(), 1);
//! # std::fs::remove_dir_all(&dir).ok();
//! # Ok::<(), rowslam::bag::BagError>(())
//! ```

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use super::mcap_write::McapWriter;
use super::{schemas, BagError};

/// The one storage file of a bag rowslam writes.
pub const MCAP_FILE: &str = "bag_0.mcap";

/// A topic added to a [`BagWriter`] (its MCAP channel id).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TopicHandle(u16);

struct Topic {
    name: String,
    type_name: String,
    qos: String,
    count: u64,
}

/// Writes one rosbag2 folder (see the module doc); dropping it unfinished
/// removes its `<dir>.partial` and leaves `<dir>` as it was.
pub struct BagWriter {
    dir: PathBuf,
    partial: PathBuf,
    mcap: Option<McapWriter<BufWriter<File>>>,
    schemas: BTreeMap<String, u16>,
    topics: Vec<Topic>,
    bounds: Option<(u64, u64)>,
}

/// `<dir>` with `suffix` appended to its last component.
fn sibling(dir: &Path, suffix: &str) -> PathBuf {
    let mut name = dir.file_name().unwrap_or_default().to_os_string();
    name.push(suffix);
    dir.with_file_name(name)
}

fn io_error(path: &Path) -> impl Fn(std::io::Error) -> BagError + '_ {
    move |error| BagError::Io {
        path: path.to_path_buf(),
        error,
    }
}

/// A leftover from an earlier run: removed if present.
fn remove_if_present(path: &Path) -> Result<(), BagError> {
    match std::fs::remove_dir_all(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(io_error(path)(e)),
        _ => Ok(()),
    }
}

/// The QoS profile a Humble publisher offers, as `ros2 bag record` stores it
/// (rosbag2_transport's YAML of `rmw_qos_profile_t`, Humble's integer enums:
/// history 3 = unknown as the graph reports it, reliability 1 = reliable,
/// durability 1 = transient local / 2 = volatile, liveliness 1 = automatic;
/// unset durations are Fast DDS's infinity, 2147483647 s 4294967295 ns). See
/// `data/field/rosbag2_testbags/talker`. `/tf_static` is latched (transient
/// local), as tf2's StaticTransformBroadcaster offers it.
fn offered_qos(topic: &str) -> String {
    let durability = if topic.ends_with("tf_static") { 1 } else { 2 };
    let infinite = "\n    sec: 2147483647\n    nsec: 4294967295";
    format!(
        "- history: 3\n  depth: 0\n  reliability: 1\n  durability: {durability}\n  \
         deadline:{infinite}\n  lifespan:{infinite}\n  liveliness: 1\n  \
         liveliness_lease_duration:{infinite}\n  avoid_ros_namespace_conventions: false"
    )
}

/// A ROS 2 topic name as rcl accepts it (letters, digits, `_`, `/`, `~`), so
/// it needs no quoting in metadata.yaml.
fn valid_topic(topic: &str) -> bool {
    !topic.is_empty()
        && !topic.starts_with(|c: char| c.is_ascii_digit())
        && topic
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '/' | '~'))
        && !topic.contains("//")
        && !topic.ends_with('/')
}

/// `s` as a YAML double-quoted scalar (yaml-cpp writes the QoS string so).
fn yaml_quoted(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

impl BagWriter {
    /// Starts a bag to become the folder `dir`. An existing `dir` is kept until
    /// [`BagWriter::finish`] and must be a rosbag2 folder (it has a
    /// metadata.yaml) or empty, so a wrong path never replaces other data.
    pub fn create(dir: &Path) -> Result<BagWriter, BagError> {
        if dir.file_name().is_none() {
            return Err(BagError::Write {
                path: dir.to_path_buf(),
                message: "a bag folder needs a name".into(),
            });
        }
        if dir.exists() {
            let is_bag = dir.join("metadata.yaml").is_file();
            let is_empty = std::fs::read_dir(dir)
                .map_err(io_error(dir))?
                .next()
                .is_none();
            if !is_bag && !is_empty {
                return Err(BagError::Write {
                    path: dir.to_path_buf(),
                    message: "exists and is not a rosbag2 folder (no metadata.yaml); \
                              not replacing it"
                        .into(),
                });
            }
        }
        let partial = sibling(dir, ".partial");
        remove_if_present(&partial)?;
        std::fs::create_dir_all(&partial).map_err(io_error(&partial))?;
        let path = partial.join(MCAP_FILE);
        let file = File::create(&path).map_err(io_error(&path))?;
        let library = concat!("rowslam ", env!("CARGO_PKG_VERSION"));
        let mcap =
            McapWriter::new(BufWriter::new(file), "ros2", library).map_err(io_error(&path))?;
        Ok(BagWriter {
            dir: dir.to_path_buf(),
            partial,
            mcap: Some(mcap),
            schemas: BTreeMap::new(),
            topics: Vec::new(),
            bounds: None,
        })
    }

    fn mcap_path(&self) -> PathBuf {
        self.partial.join(MCAP_FILE)
    }

    fn error(&self, message: String) -> BagError {
        BagError::Write {
            path: self.dir.clone(),
            message,
        }
    }

    fn mcap(&mut self) -> Result<&mut McapWriter<BufWriter<File>>, BagError> {
        let path = self.mcap_path();
        self.mcap.as_mut().ok_or(BagError::Write {
            path,
            message: "the writer already failed".into(),
        })
    }

    /// Adds `topic` carrying `type_name` (`pkg/msg/Type`, one of
    /// [`schemas::WRITABLE_TYPES`]); its schema is stored once per type.
    pub fn add_topic(&mut self, topic: &str, type_name: &str) -> Result<TopicHandle, BagError> {
        if !valid_topic(topic) {
            return Err(self.error(format!("'{topic}' is not a valid ROS 2 topic name")));
        }
        if self.topics.iter().any(|t| t.name == topic) {
            return Err(self.error(format!("topic {topic} added twice")));
        }
        let Some(definition) = schemas::message_definition(type_name) else {
            return Err(self.error(format!(
                "topic {topic}: unknown message type '{type_name}' (known: {})",
                schemas::WRITABLE_TYPES.join(", ")
            )));
        };
        let path = self.mcap_path();
        let schema = match self.schemas.get(type_name) {
            Some(&id) => id,
            None => {
                let id = self
                    .mcap()?
                    .add_schema(type_name, "ros2msg", definition.as_bytes())
                    .map_err(io_error(&path))?;
                self.schemas.insert(type_name.to_string(), id);
                id
            }
        };
        let qos = offered_qos(topic);
        let metadata = BTreeMap::from([("offered_qos_profiles".to_string(), qos.clone())]);
        let id = self
            .mcap()?
            .add_channel(schema, topic, "cdr", metadata)
            .map_err(io_error(&path))?;
        self.topics.push(Topic {
            name: topic.to_string(),
            type_name: type_name.to_string(),
            qos,
            count: 0,
        });
        Ok(TopicHandle(id))
    }

    /// Writes one CDR-serialized message (e.g. from [`super::cdr::encode_imu`])
    /// received at `log_time_ns` (nanoseconds since the epoch, or simulated time).
    pub fn write(
        &mut self,
        topic: TopicHandle,
        log_time_ns: u64,
        cdr: &[u8],
    ) -> Result<(), BagError> {
        let index = usize::from(topic.0).wrapping_sub(1);
        if index >= self.topics.len() {
            return Err(self.error(format!("topic handle {} is not from this writer", topic.0)));
        }
        let path = self.mcap_path();
        let result = self.mcap()?.write(topic.0, log_time_ns, cdr);
        if let Err(e) = result {
            self.mcap = None;
            return Err(io_error(&path)(e));
        }
        self.topics[index].count += 1;
        self.bounds = Some(match self.bounds {
            None => (log_time_ns, log_time_ns),
            Some((a, b)) => (a.min(log_time_ns), b.max(log_time_ns)),
        });
        Ok(())
    }

    /// Completes the MCAP file and metadata.yaml, flushed to disk, then puts
    /// the folder in place of `dir` (see the module doc).
    pub fn finish(mut self) -> Result<(), BagError> {
        let path = self.mcap_path();
        let mcap =
            (self.mcap.take()).ok_or_else(|| self.error("the writer already failed".into()))?;
        let file = mcap
            .finish()
            .and_then(|w| w.into_inner().map_err(|e| e.into_error()))
            .map_err(io_error(&path))?;
        file.sync_all().map_err(io_error(&path))?;
        let meta_path = self.partial.join("metadata.yaml");
        let mut meta = File::create(&meta_path).map_err(io_error(&meta_path))?;
        meta.write_all(self.metadata_yaml().as_bytes())
            .and_then(|()| meta.sync_all())
            .map_err(io_error(&meta_path))?;
        self.swap_in()
    }

    /// Moves the old `dir` away, the new one in, then removes the old one.
    fn swap_in(&self) -> Result<(), BagError> {
        crate::graph::io::replace_dir(&self.partial, &self.dir).map_err(io_error(&self.dir))
    }

    /// metadata.yaml as Humble's rosbag2 writes it (yaml-cpp's block layout,
    /// keys in its order), version 5: `files` present, no `custom_data`,
    /// `type_description_hash` or `ros_distro` (versions 6 to 8, Iron on).
    fn metadata_yaml(&self) -> String {
        let (start, end) = self.bounds.unwrap_or((0, 0));
        let duration = end - start;
        let count: u64 = self.topics.iter().map(|t| t.count).sum();
        let mut y = String::from("rosbag2_bagfile_information:\n  version: 5\n");
        y += "  storage_identifier: mcap\n";
        y += &format!("  duration:\n    nanoseconds: {duration}\n");
        y += &format!("  starting_time:\n    nanoseconds_since_epoch: {start}\n");
        y += &format!("  message_count: {count}\n");
        if self.topics.is_empty() {
            y += "  topics_with_message_count: []\n";
        } else {
            y += "  topics_with_message_count:\n";
        }
        for t in &self.topics {
            y += &format!("    - topic_metadata:\n        name: {}\n", t.name);
            y += &format!("        type: {}\n", t.type_name);
            y += "        serialization_format: cdr\n";
            y += &format!("        offered_qos_profiles: {}\n", yaml_quoted(&t.qos));
            y += &format!("      message_count: {}\n", t.count);
        }
        y += "  compression_format: \"\"\n  compression_mode: \"\"\n";
        y += &format!("  relative_file_paths:\n    - {MCAP_FILE}\n");
        y += &format!("  files:\n    - path: {MCAP_FILE}\n");
        y += &format!("      starting_time:\n        nanoseconds_since_epoch: {start}\n");
        y += &format!("      duration:\n        nanoseconds: {duration}\n");
        y += &format!("      message_count: {count}");
        y
    }
}

impl Drop for BagWriter {
    /// An unfinished bag is not left behind as if it were one.
    fn drop(&mut self) {
        if self.partial.exists() {
            self.mcap = None;
            let _ = std::fs::remove_dir_all(&self.partial);
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::bag::{cdr, Bag};

    fn temp(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("rowslam-writer-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn a_dropped_writer_leaves_no_bag_and_keeps_the_old_one() {
        let dir = temp("dropped");
        {
            let mut w = BagWriter::create(&dir).unwrap();
            let t = w.add_topic("/chatter", "std_msgs/msg/String").unwrap();
            w.write(t, 5, &cdr::encode_string("lost")).unwrap();
        }
        assert!(!dir.exists());
        assert!(!sibling(&dir, ".partial").exists());
        // A finished bag, then an unfinished replacement: the first survives.
        let mut w = BagWriter::create(&dir).unwrap();
        let t = w.add_topic("/chatter", "std_msgs/msg/String").unwrap();
        w.write(t, 5, &cdr::encode_string("kept")).unwrap();
        w.finish().unwrap();
        let mut w = BagWriter::create(&dir).unwrap();
        let t = w.add_topic("/chatter", "std_msgs/msg/String").unwrap();
        w.write(t, 6, &cdr::encode_string("lost")).unwrap();
        drop(w);
        let bag = Bag::open(&dir).unwrap();
        assert_eq!(bag.messages.len(), 1);
        assert_eq!(cdr::decode_string(&bag.messages[0].data).unwrap(), "kept");
        // Finishing replaces it.
        let mut w = BagWriter::create(&dir).unwrap();
        let t = w.add_topic("/other", "std_msgs/msg/String").unwrap();
        w.write(t, 7, &cdr::encode_string("new")).unwrap();
        w.write(t, 9, &cdr::encode_string("newer")).unwrap();
        w.finish().unwrap();
        let bag = Bag::open(&dir).unwrap();
        assert_eq!(bag.topics()["/other"].count, 2);
        assert!(!bag.topics().contains_key("/chatter"));
        assert!(!sibling(&dir, ".old").exists() && !sibling(&dir, ".partial").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn bad_requests_are_named_errors() {
        let dir = temp("bad");
        let mut w = BagWriter::create(&dir).unwrap();
        let err = w
            .add_topic("/points", "sensor_msgs/msg/PointCloud2")
            .unwrap_err();
        assert!(
            err.to_string().contains("sensor_msgs/msg/PointCloud2"),
            "{err}"
        );
        let err = w.add_topic("bad topic", "std_msgs/msg/String").unwrap_err();
        assert!(err.to_string().contains("'bad topic'"), "{err}");
        w.add_topic("/a", "std_msgs/msg/String").unwrap();
        let err = w.add_topic("/a", "std_msgs/msg/String").unwrap_err();
        assert!(err.to_string().contains("twice"), "{err}");
        let err = w.write(TopicHandle(9), 0, &[]).unwrap_err();
        assert!(err.to_string().contains("not from this writer"), "{err}");
        drop(w);
        // A folder that is not a bag is never replaced.
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("notes.txt"), "mine").unwrap();
        let err = BagWriter::create(&dir).err().unwrap().to_string();
        assert!(err.contains("not a rosbag2 folder"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn metadata_matches_the_messages() {
        let dir = temp("meta");
        let mut w = BagWriter::create(&dir).unwrap();
        let a = w.add_topic("/tf_static", "tf2_msgs/msg/TFMessage").unwrap();
        let b = w.add_topic("/chatter", "std_msgs/msg/String").unwrap();
        w.add_topic("/unused", "std_msgs/msg/String").unwrap();
        w.write(a, 1_000, &cdr::encode_tf(&[])).unwrap();
        w.write(b, 4_000, &cdr::encode_string("x")).unwrap();
        w.write(b, 2_500, &cdr::encode_string("y")).unwrap();
        w.finish().unwrap();
        let yaml = std::fs::read_to_string(dir.join("metadata.yaml")).unwrap();
        assert!(yaml.contains("  version: 5\n"));
        assert!(yaml.contains("  duration:\n    nanoseconds: 3000\n"));
        assert!(yaml.contains("nanoseconds_since_epoch: 1000\n"));
        assert!(yaml.contains("  message_count: 3\n"));
        assert!(yaml.contains("name: /chatter\n        type: std_msgs/msg/String\n"));
        assert!(yaml.contains("durability: 1\\n"));
        assert!(yaml.contains("      message_count: 0\n"));
        let bag = Bag::open(&dir).unwrap();
        assert_eq!(bag.messages.len(), 3);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
