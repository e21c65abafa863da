//! A bag's messages one at a time, in log-time order, with memory bounded by the
//! largest chunk rather than the bag: each MCAP file is read through mcap's
//! sans-io [`LinearReader`] from a buffered file, and the files of a split bag
//! are merged by log time (each file's own order kept, as rosbag2 writes them).
//!
//! A file that ends early or is corrupt ends its own stream with the error; the
//! other files go on, and [`BagStream::stops`] says where each one stopped.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader};

use super::{bag_files, BagError, BagMessage};

/// Where a file's stream ended before its end, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct StreamStop {
    pub path: PathBuf,
    /// The log time (ns) of the last message read from it; `None` before any.
    pub last_log_time: Option<u64>,
    /// What was wrong (without the path).
    pub message: String,
}

/// One MCAP file read record by record.
struct FileStream {
    path: PathBuf,
    index: usize,
    file: BufReader<File>,
    reader: LinearReader,
    /// Schema id → type name; channel id → (topic, schema id, encoding).
    schemas: BTreeMap<u16, String>,
    channels: BTreeMap<u16, (String, u16, String)>,
    last_log_time: Option<u64>,
    done: bool,
}

impl FileStream {
    fn open(path: &Path, index: usize) -> Result<FileStream, BagError> {
        let file = File::open(path).map_err(|error| BagError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        Ok(FileStream {
            path: path.to_path_buf(),
            index,
            file: BufReader::with_capacity(1 << 20, file),
            reader: LinearReader::new(),
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            last_log_time: None,
            done: false,
        })
    }

    /// The next message, `None` at the end, or the error that ends the file.
    fn next_message(&mut self) -> Option<Result<BagMessage, BagError>> {
        if self.done {
            return None;
        }
        let result = self.read_message();
        if !matches!(result, Some(Ok(_))) {
            self.done = true;
        }
        if let Some(Ok(m)) = &result {
            self.last_log_time = Some(m.log_time);
        }
        result
    }

    fn read_message(&mut self) -> Option<Result<BagMessage, BagError>> {
        let path = self.path.clone();
        let mcap_error = |message: String| BagError::Mcap {
            path: path.clone(),
            message,
        };
        while let Some(event) = self.reader.next_event() {
            match event {
                Err(e) => return Some(Err(mcap_error(e.to_string()))),
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let buf = self.reader.insert(need);
                    match self.file.read(buf) {
                        Ok(n) => self.reader.notify_read(n),
                        Err(error) => {
                            return Some(Err(BagError::Io {
                                path: self.path.clone(),
                                error,
                            }))
                        }
                    }
                }
                Ok(LinearReadEvent::Record { opcode, data }) => {
                    let record = match mcap::parse_record(opcode, data) {
                        Ok(r) => r,
                        Err(e) => return Some(Err(mcap_error(e.to_string()))),
                    };
                    match record {
                        Record::Schema { header, .. } => {
                            self.schemas.insert(header.id, header.name);
                        }
                        Record::Channel(c) => {
                            self.channels
                                .insert(c.id, (c.topic, c.schema_id, c.message_encoding));
                        }
                        Record::Message { header, data } => {
                            let Some((topic, schema, encoding)) =
                                self.channels.get(&header.channel_id)
                            else {
                                return Some(Err(mcap_error(format!(
                                    "message at {} ns on unknown channel {}",
                                    header.log_time, header.channel_id
                                ))));
                            };
                            return Some(Ok(BagMessage {
                                topic: topic.clone(),
                                type_name: self.schemas.get(schema).cloned().unwrap_or_default(),
                                encoding: encoding.clone(),
                                log_time: header.log_time,
                                publish_time: header.publish_time,
                                data: data.into_owned(),
                                file: self.index,
                            }));
                        }
                        _ => {}
                    }
                }
            }
        }
        None
    }
}

/// The messages of a bag in log-time order; see the module docs.
pub struct BagStream {
    pub files: Vec<PathBuf>,
    streams: Vec<FileStream>,
    /// The next message of each file, read ahead for the merge.
    heads: Vec<Option<BagMessage>>,
    stops: Vec<StreamStop>,
}

impl BagStream {
    /// Opens an `.mcap` file, or a rosbag2 folder (or its `metadata.yaml`).
    pub fn open(path: &Path) -> Result<BagStream, BagError> {
        let files = bag_files(path)?;
        let mut streams = files
            .iter()
            .enumerate()
            .map(|(i, f)| FileStream::open(f, i))
            .collect::<Result<Vec<_>, _>>()?;
        let mut stops = Vec::new();
        let heads = streams
            .iter_mut()
            .map(|s| next_or_stop(s, &mut stops))
            .collect();
        Ok(BagStream {
            files,
            streams,
            heads,
            stops,
        })
    }

    /// The files whose stream ended early so far, with where and why.
    pub fn stops(&self) -> &[StreamStop] {
        &self.stops
    }
}

fn next_or_stop(stream: &mut FileStream, stops: &mut Vec<StreamStop>) -> Option<BagMessage> {
    match stream.next_message()? {
        Ok(m) => Some(m),
        Err(e) => {
            let message = match e {
                BagError::Mcap { message, .. } => message,
                other => other.to_string(),
            };
            stops.push(StreamStop {
                path: stream.path.clone(),
                last_log_time: stream.last_log_time,
                message,
            });
            None
        }
    }
}

impl Iterator for BagStream {
    type Item = BagMessage;

    /// The earliest head (the lowest file index among equal stamps).
    fn next(&mut self) -> Option<BagMessage> {
        let (i, _) = self
            .heads
            .iter()
            .enumerate()
            .filter_map(|(i, h)| Some((i, h.as_ref()?.log_time)))
            .min_by_key(|&(i, t)| (t, i))?;
        let next = next_or_stop(&mut self.streams[i], &mut self.stops);
        std::mem::replace(&mut self.heads[i], next)
    }
}
