//! A small MCAP writer whose bytes depend only on what is written: zstd chunks,
//! a message index per channel and chunk, and a summary (schemas, channels,
//! statistics, chunk indexes, summary offsets) in id order, every CRC filled.
//!
//! The mcap crate's `Writer` would do, but it collects the summary's schemas
//! and channels in `HashMap`s and writes them in their (random) iteration
//! order, so two runs of the same input differ; rowslam promises identical
//! bytes. Record layouts follow the MCAP specification
//! (<https://mcap.dev/spec>, version 0x30 "0"); files written here are read back
//! by the mcap crate, Python `mcap` and rosbags in the tests.

use std::collections::BTreeMap;
use std::io::{self, Write};

const MAGIC: &[u8] = b"\x89MCAP0\r\n";
const HEADER: u8 = 0x01;
const FOOTER: u8 = 0x02;
const SCHEMA: u8 = 0x03;
const CHANNEL: u8 = 0x04;
const MESSAGE: u8 = 0x05;
const CHUNK: u8 = 0x06;
const MESSAGE_INDEX: u8 = 0x07;
const CHUNK_INDEX: u8 = 0x08;
const STATISTICS: u8 = 0x0b;
const SUMMARY_OFFSET: u8 = 0x0e;
const DATA_END: u8 = 0x0f;

/// Uncompressed bytes after which a chunk is closed: the C++ MCAP writer's
/// default (768 KiB), which rosbag2's MCAP plugin keeps; one colour image
/// then fills a chunk of its own.
const CHUNK_SIZE: usize = 768 * 1024;
/// zstd's default level; the bytes are fixed by the level and the vendored
/// zstd version (single-threaded).
const ZSTD_LEVEL: i32 = 3;

/// Little-endian MCAP primitives appended to a buffer.
#[derive(Default)]
struct Buf(Vec<u8>);

impl Buf {
    fn u8(&mut self, v: u8) -> &mut Self {
        self.0.push(v);
        self
    }
    fn u16(&mut self, v: u16) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u32(&mut self, v: u32) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u64(&mut self, v: u64) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    /// A string or byte array with a u32 length prefix.
    fn bytes32(&mut self, v: &[u8]) -> io::Result<&mut Self> {
        self.u32(len32(v.len())?);
        self.0.extend_from_slice(v);
        Ok(self)
    }
    fn str(&mut self, v: &str) -> io::Result<&mut Self> {
        self.bytes32(v.as_bytes())
    }
    /// A record: opcode, u64 content length, content.
    fn record(&mut self, op: u8, content: &Buf) -> &mut Self {
        self.u8(op).u64(content.0.len() as u64);
        self.0.extend_from_slice(&content.0);
        self
    }
}

fn len32(n: usize) -> io::Result<u32> {
    u32::try_from(n).map_err(|_| {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("{n} bytes do not fit an MCAP u32 length"),
        )
    })
}

struct Schema {
    name: String,
    encoding: String,
    data: Vec<u8>,
}

struct Channel {
    schema_id: u16,
    topic: String,
    message_encoding: String,
    metadata: BTreeMap<String, String>,
}

/// The open chunk: its records, time bounds and per-channel (log time, offset).
#[derive(Default)]
struct Chunk {
    records: Buf,
    bounds: Option<(u64, u64)>,
    index: BTreeMap<u16, Vec<(u64, u64)>>,
}

struct ChunkIndex {
    bounds: (u64, u64),
    start: u64,
    length: u64,
    message_index_offsets: BTreeMap<u16, u64>,
    message_index_length: u64,
    compressed_size: u64,
    uncompressed_size: u64,
}

/// Writes one MCAP file to `out` (ids start at 1, as the spec reserves 0).
pub(crate) struct McapWriter<W: Write> {
    out: W,
    pos: u64,
    data_crc: crc32fast::Hasher,
    schemas: Vec<Schema>,
    channels: Vec<Channel>,
    sequences: Vec<u32>,
    chunk: Chunk,
    chunk_indexes: Vec<ChunkIndex>,
    counts: BTreeMap<u16, u64>,
    bounds: Option<(u64, u64)>,
}

fn widen(bounds: Option<(u64, u64)>, t: u64) -> Option<(u64, u64)> {
    Some(bounds.map_or((t, t), |(a, b)| (a.min(t), b.max(t))))
}

impl<W: Write> McapWriter<W> {
    pub(crate) fn new(out: W, profile: &str, library: &str) -> io::Result<Self> {
        let mut w = McapWriter {
            out,
            pos: 0,
            data_crc: crc32fast::Hasher::new(),
            schemas: Vec::new(),
            channels: Vec::new(),
            sequences: Vec::new(),
            chunk: Chunk::default(),
            chunk_indexes: Vec::new(),
            counts: BTreeMap::new(),
            bounds: None,
        };
        let mut header = Buf::default();
        header.str(profile)?.str(library)?;
        let mut b = Buf(MAGIC.to_vec());
        b.record(HEADER, &header);
        w.emit(&b.0)?;
        Ok(w)
    }

    /// Writes data-section bytes, counting them into the data CRC.
    fn emit(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.out.write_all(bytes)?;
        self.data_crc.update(bytes);
        self.pos += bytes.len() as u64;
        Ok(())
    }

    fn schema_record(id: u16, s: &Schema) -> io::Result<Buf> {
        let mut c = Buf::default();
        c.u16(id).str(&s.name)?.str(&s.encoding)?.bytes32(&s.data)?;
        Ok(c)
    }

    fn channel_record(id: u16, ch: &Channel) -> io::Result<Buf> {
        let mut map = Buf::default();
        for (k, v) in &ch.metadata {
            map.str(k)?.str(v)?;
        }
        let mut c = Buf::default();
        c.u16(id)
            .u16(ch.schema_id)
            .str(&ch.topic)?
            .str(&ch.message_encoding)?
            .bytes32(&map.0)?;
        Ok(c)
    }

    fn next_id(n: usize) -> io::Result<u16> {
        u16::try_from(n + 1).map_err(|_| {
            io::Error::new(
                io::ErrorKind::InvalidInput,
                "more than 65535 schemas or channels",
            )
        })
    }

    /// Adds a schema (written to the data section at once) and returns its id.
    pub(crate) fn add_schema(
        &mut self,
        name: &str,
        encoding: &str,
        data: &[u8],
    ) -> io::Result<u16> {
        let id = Self::next_id(self.schemas.len())?;
        let schema = Schema {
            name: name.into(),
            encoding: encoding.into(),
            data: data.to_vec(),
        };
        let mut b = Buf::default();
        b.record(SCHEMA, &Self::schema_record(id, &schema)?);
        // Records outside chunks go between chunks, never into the middle of one.
        self.flush_chunk()?;
        self.emit(&b.0)?;
        self.schemas.push(schema);
        Ok(id)
    }

    pub(crate) fn add_channel(
        &mut self,
        schema_id: u16,
        topic: &str,
        message_encoding: &str,
        metadata: BTreeMap<String, String>,
    ) -> io::Result<u16> {
        let id = Self::next_id(self.channels.len())?;
        let channel = Channel {
            schema_id,
            topic: topic.into(),
            message_encoding: message_encoding.into(),
            metadata,
        };
        let mut b = Buf::default();
        b.record(CHANNEL, &Self::channel_record(id, &channel)?);
        self.flush_chunk()?;
        self.emit(&b.0)?;
        self.channels.push(channel);
        self.sequences.push(0);
        Ok(id)
    }

    /// Appends a message to the open chunk (publish time = log time, as
    /// rosbag2 records a received message); `channel` must come from
    /// [`Self::add_channel`].
    pub(crate) fn write(&mut self, channel: u16, log_time: u64, data: &[u8]) -> io::Result<()> {
        let sequence = self
            .sequences
            .get_mut(usize::from(channel).wrapping_sub(1))
            .ok_or_else(|| {
                io::Error::new(io::ErrorKind::InvalidInput, format!("no channel {channel}"))
            })?;
        let mut c = Buf::default();
        c.u16(channel).u32(*sequence).u64(log_time).u64(log_time);
        c.0.extend_from_slice(data);
        *sequence = sequence.wrapping_add(1);
        let offset = self.chunk.records.0.len() as u64;
        self.chunk.records.record(MESSAGE, &c);
        self.chunk
            .index
            .entry(channel)
            .or_default()
            .push((log_time, offset));
        self.chunk.bounds = widen(self.chunk.bounds, log_time);
        self.bounds = widen(self.bounds, log_time);
        *self.counts.entry(channel).or_insert(0) += 1;
        if self.chunk.records.0.len() >= CHUNK_SIZE {
            self.flush_chunk()?;
        }
        Ok(())
    }

    /// Writes the open chunk (if any message is in it) and its message indexes.
    fn flush_chunk(&mut self) -> io::Result<()> {
        let chunk = std::mem::take(&mut self.chunk);
        let Some(bounds) = chunk.bounds else {
            return Ok(());
        };
        let records = chunk.records.0;
        let compressed = zstd::bulk::compress(&records, ZSTD_LEVEL)?;
        let mut c = Buf::default();
        c.u64(bounds.0)
            .u64(bounds.1)
            .u64(records.len() as u64)
            .u32(crc32fast::hash(&records))
            .str("zstd")?
            .u64(compressed.len() as u64);
        c.0.extend_from_slice(&compressed);
        let start = self.pos;
        let mut b = Buf::default();
        b.record(CHUNK, &c);
        self.emit(&b.0)?;
        let length = self.pos - start;
        let mut message_index_offsets = BTreeMap::new();
        for (channel, entries) in &chunk.index {
            let mut pairs = Buf::default();
            for (t, offset) in entries {
                pairs.u64(*t).u64(*offset);
            }
            let mut c = Buf::default();
            c.u16(*channel).bytes32(&pairs.0)?;
            message_index_offsets.insert(*channel, self.pos);
            let mut b = Buf::default();
            b.record(MESSAGE_INDEX, &c);
            self.emit(&b.0)?;
        }
        self.chunk_indexes.push(ChunkIndex {
            bounds,
            start,
            length,
            message_index_offsets,
            message_index_length: self.pos - start - length,
            compressed_size: compressed.len() as u64,
            uncompressed_size: records.len() as u64,
        });
        Ok(())
    }

    /// Closes the data section and writes the summary, footer and magic;
    /// returns the stream (flushed).
    pub(crate) fn finish(mut self) -> io::Result<W> {
        self.flush_chunk()?;
        let data_crc = std::mem::take(&mut self.data_crc).finalize();
        let mut c = Buf::default();
        c.u32(data_crc);
        let mut b = Buf::default();
        b.record(DATA_END, &c);
        self.emit(&b.0)?;

        let summary_start = self.pos;
        let mut summary = Buf::default();
        let mut groups: Vec<(u8, u64, u64)> = Vec::new();
        let mut group = |op: u8, records: Vec<Buf>, summary: &mut Buf| {
            if records.is_empty() {
                return;
            }
            let start = summary_start + summary.0.len() as u64;
            for r in &records {
                summary.record(op, r);
            }
            let end = summary_start + summary.0.len() as u64;
            groups.push((op, start, end - start));
        };
        let schemas = (self.schemas.iter().enumerate())
            .map(|(i, s)| Self::schema_record(Self::next_id(i)?, s))
            .collect::<io::Result<Vec<_>>>()?;
        group(SCHEMA, schemas, &mut summary);
        let channels = (self.channels.iter().enumerate())
            .map(|(i, ch)| Self::channel_record(Self::next_id(i)?, ch))
            .collect::<io::Result<Vec<_>>>()?;
        group(CHANNEL, channels, &mut summary);
        group(STATISTICS, vec![self.statistics()?], &mut summary);
        let chunk_indexes = (self.chunk_indexes.iter())
            .map(Self::chunk_index_record)
            .collect::<io::Result<Vec<_>>>()?;
        group(CHUNK_INDEX, chunk_indexes, &mut summary);

        let summary_offset_start = summary_start + summary.0.len() as u64;
        for (op, start, length) in groups {
            let mut c = Buf::default();
            c.u8(op).u64(start).u64(length);
            summary.record(SUMMARY_OFFSET, &c);
        }
        // The footer's CRC covers the summary up to and including its own
        // two offsets.
        summary
            .u8(FOOTER)
            .u64(20)
            .u64(summary_start)
            .u64(summary_offset_start);
        let summary_crc = crc32fast::hash(&summary.0);
        summary.u32(summary_crc);
        summary.0.extend_from_slice(MAGIC);
        self.out.write_all(&summary.0)?;
        self.out.flush()?;
        Ok(self.out)
    }

    fn statistics(&self) -> io::Result<Buf> {
        let mut counts = Buf::default();
        for (channel, n) in &self.counts {
            counts.u16(*channel).u64(*n);
        }
        let (start, end) = self.bounds.unwrap_or((0, 0));
        let mut c = Buf::default();
        c.u64(self.counts.values().sum())
            .u16(Self::next_id(self.schemas.len())? - 1)
            .u32(len32(self.channels.len())?)
            .u32(0)
            .u32(0)
            .u32(len32(self.chunk_indexes.len())?)
            .u64(start)
            .u64(end)
            .bytes32(&counts.0)?;
        Ok(c)
    }

    fn chunk_index_record(ci: &ChunkIndex) -> io::Result<Buf> {
        let mut offsets = Buf::default();
        for (channel, offset) in &ci.message_index_offsets {
            offsets.u16(*channel).u64(*offset);
        }
        let mut c = Buf::default();
        c.u64(ci.bounds.0)
            .u64(ci.bounds.1)
            .u64(ci.start)
            .u64(ci.length)
            .bytes32(&offsets.0)?
            .u64(ci.message_index_length)
            .str("zstd")?
            .u64(ci.compressed_size)
            .u64(ci.uncompressed_size);
        Ok(c)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// The mcap crate (an independent reader) checks every CRC and index here.
    #[test]
    fn the_mcap_crate_reads_what_is_written() {
        let mut w = McapWriter::new(Vec::new(), "ros2", "test").unwrap();
        let s = w
            .add_schema("std_msgs/msg/String", "ros2msg", b"string data\n")
            .unwrap();
        let meta = BTreeMap::from([("k".to_string(), "v".to_string())]);
        let a = w.add_channel(s, "/a", "cdr", meta.clone()).unwrap();
        let b = w.add_channel(s, "/b", "cdr", BTreeMap::new()).unwrap();
        let big = vec![7u8; CHUNK_SIZE];
        w.write(a, 30, b"one").unwrap();
        w.write(b, 10, &big).unwrap();
        w.write(a, 20, b"three").unwrap();
        assert!(w.write(9, 0, b"").is_err());
        let bytes = w.finish().unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let stats = summary.stats.clone().unwrap();
        assert_eq!((stats.message_count, stats.chunk_count), (3, 2));
        assert_eq!((stats.message_start_time, stats.message_end_time), (10, 30));
        assert_eq!(summary.channels[&a].metadata, meta);
        assert_eq!(summary.channels[&b].topic, "/b");
        let messages: Vec<_> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap())
            .collect();
        assert_eq!(messages.len(), 3);
        assert_eq!(&messages[0].data[..], b"one");
        assert_eq!(messages[1].data.len(), CHUNK_SIZE);
        assert_eq!(messages[2].sequence, 1);
        // Indexed reads go through the chunk and message indexes.
        for ci in &summary.chunk_indexes {
            let idx = summary.read_message_indexes(&bytes, ci).unwrap();
            for (channel, entries) in idx {
                for e in entries {
                    let m = summary.seek_message(&bytes, ci, &e).unwrap();
                    assert_eq!(m.channel.id, channel.id);
                    assert_eq!(m.log_time, e.log_time);
                }
            }
        }
    }
}
