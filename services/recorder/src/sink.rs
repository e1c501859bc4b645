//! The MCAP file of a recording: one channel per topic (CDR messages with their ROS 2 message
//! definition, or JSON with a JSON Schema; the iceoryx2 type name, size and service in the
//! channel metadata), log and publish time from the message header (simulated time),
//! per-channel counts and sequence gaps, the scenario attached, and a closing metadata record
//! with the counts.
//!
//! Chunks are zstd-compressed (in the recorder's thread) and written to the file as each completes (no user-space
//! buffer in between), so after a SIGKILL everything up to the last completed chunk is on disk.

use anyhow::{Context, Result};
use mcap::records::MessageHeader;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};

/// Messages and losses of one channel.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct ChannelStats {
    /// MCAP channel id.
    pub id: u16,
    /// Topic.
    pub topic: String,
    /// Messages written.
    pub messages: u64,
    /// Places where the publisher's sequence number jumped.
    pub gaps: u64,
    /// Messages missing at those places.
    pub missing: u64,
    /// Next expected sequence number.
    pub next_seq: Option<u64>,
}

/// An MCAP recording being written.
pub struct Sink {
    writer: mcap::Writer<File>,
    /// Per channel, in the order added.
    pub channels: Vec<ChannelStats>,
    from_start: bool,
    /// The file.
    pub path: PathBuf,
    /// One message's bytes, reused.
    buf: Vec<u8>,
}

/// A channel's schema and message encoding.
pub enum Schema<'a> {
    /// JSON messages described by a JSON Schema.
    Json {
        /// Schema name.
        name: &'a str,
        /// The JSON Schema.
        schema: &'a serde_json::Value,
    },
    /// CDR messages (little-endian, with the encapsulation header) described by a ROS 2
    /// message definition.
    Cdr(&'a crate::schema::Ros2Msg),
}

impl Schema<'_> {
    /// The message encoding, the schema's name, its encoding and its bytes.
    pub fn parts(&self) -> Result<(&'static str, &str, &'static str, std::borrow::Cow<'_, [u8]>)> {
        Ok(match self {
            Schema::Json { name, schema } => (
                "json",
                name,
                "jsonschema",
                serde_json::to_vec(schema)?.into(),
            ),
            Schema::Cdr(m) => ("cdr", &m.name[..], "ros2msg", m.text.as_bytes().into()),
        })
    }
}

/// Size of a chunk before compression: ~0.7 s of paper-a-sensors's topics (1.5 MB/s), what
/// a SIGKILL of the recorder can lose. The writer keeps an index entry of about 1 KB per
/// chunk until the file is finished (MCAP's summary lists every chunk): 1 MB chunks keep
/// that growth to about 1.5 KB/s, a quarter of what 256 KB chunks gave.
const CHUNK_BYTES: u64 = 1024 * 1024;

/// zstd level 1: on the 1 kHz topics of a flight (`cargo bench -p recorder --bench sink`)
/// it compresses as well as the default level 3 and costs 15% less time per message.
const ZSTD_LEVEL: u32 = 1;

impl Sink {
    /// Creates the file. `from_start`: the recording began before any message was sent, so a
    /// first sequence number above 0 counts as a gap (false for an attached recorder).
    pub fn create(path: &Path, from_start: bool, run: &BTreeMap<String, String>) -> Result<Self> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let opts = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(ZSTD_LEVEL)
            // In the recorder's own thread: no worker threads of the compressor competing
            // with the flight's processes for the cores.
            .compression_threads(0)
            .chunk_size(Some(CHUNK_BYTES))
            .profile("")
            .library(format!(
                "flightstack-recorder {}",
                env!("CARGO_PKG_VERSION")
            ));
        let mut writer = opts.create(file).context("starting the MCAP file")?;
        writer
            .write_metadata(&mcap::records::Metadata {
                name: "run".into(),
                metadata: run.clone(),
            })
            .context("writing the run metadata")?;
        Ok(Self {
            writer,
            channels: Vec::new(),
            from_start,
            path: path.into(),
            buf: Vec::with_capacity(8192),
        })
    }

    /// Attaches a file (the scenario).
    pub fn attach(&mut self, name: &str, media_type: &str, data: &[u8]) -> Result<()> {
        self.writer
            .attach(&mcap::Attachment {
                log_time: 0,
                create_time: 0,
                name: name.into(),
                media_type: media_type.into(),
                data: data.into(),
            })
            .context("attaching")
    }

    /// Adds a channel with its schema; returns its index.
    pub fn add_channel(
        &mut self,
        topic: &str,
        schema: Schema,
        metadata: BTreeMap<String, String>,
    ) -> Result<usize> {
        let (message_encoding, name, encoding, data) = schema.parts()?;
        let sid = self
            .writer
            .add_schema(name, encoding, &data)
            .context("adding a schema")?;
        let id = self
            .writer
            .add_channel(sid, topic, message_encoding, &metadata)
            .context("adding a channel")?;
        self.channels.push(ChannelStats {
            id,
            topic: topic.into(),
            ..ChannelStats::default()
        });
        Ok(self.channels.len() - 1)
    }

    /// Writes one message of JSON channel `ch` with the publisher's sequence number `seq`,
    /// stamped with simulated time `time_ns`.
    pub fn write<T: Serialize>(
        &mut self,
        ch: usize,
        seq: u64,
        time_ns: u64,
        value: &T,
    ) -> Result<()> {
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        serde_json::to_writer(&mut buf, value)?;
        let r = self.write_bytes(ch, seq, time_ns, &buf);
        self.buf = buf;
        r
    }

    /// Writes one message of CDR channel `ch`: the encapsulation header, then `payload`, the
    /// message's bytes as they lie in shared memory (`Payload::wire_bytes`).
    pub fn write_cdr(&mut self, ch: usize, seq: u64, time_ns: u64, payload: &[u8]) -> Result<()> {
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        buf.extend_from_slice(&ipc_types::CDR_LE_HEADER);
        buf.extend_from_slice(payload);
        let r = self.write_bytes(ch, seq, time_ns, &buf);
        self.buf = buf;
        r
    }

    /// Writes one message of channel `ch` already encoded in its message encoding (a
    /// derived view's JSON).
    pub fn write_bytes(&mut self, ch: usize, seq: u64, time_ns: u64, data: &[u8]) -> Result<()> {
        let c = &mut self.channels[ch];
        let expected = c.next_seq.unwrap_or(if self.from_start { 0 } else { seq });
        if seq > expected {
            c.gaps += 1;
            c.missing += seq - expected;
        }
        c.next_seq = Some(seq + 1);
        c.messages += 1;
        let header = MessageHeader {
            channel_id: c.id,
            sequence: seq as u32,
            log_time: time_ns,
            publish_time: time_ns,
        };
        self.writer
            .write_to_known_channel(&header, data)
            .with_context(|| format!("writing {}", c.topic))
    }

    /// Sequence gaps over every channel.
    pub fn gaps(&self) -> u64 {
        self.channels.iter().map(|c| c.gaps).sum()
    }

    /// Messages written over every channel.
    pub fn messages(&self) -> u64 {
        self.channels.iter().map(|c| c.messages).sum()
    }

    /// Writes the counts as the `recording` metadata record and finishes the file (summary,
    /// indexes, footer).
    pub fn finish(mut self) -> Result<Vec<ChannelStats>> {
        let mut m = BTreeMap::new();
        for c in &self.channels {
            m.insert(format!("{}.messages", c.topic), c.messages.to_string());
            m.insert(format!("{}.gaps", c.topic), c.gaps.to_string());
            m.insert(format!("{}.missing", c.topic), c.missing.to_string());
        }
        m.insert("complete".into(), "true".into());
        self.writer
            .write_metadata(&mcap::records::Metadata {
                name: "recording".into(),
                metadata: m,
            })
            .context("writing the counts")?;
        self.writer.finish().context("finishing the MCAP file")?;
        Ok(self.channels)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_are_counted_against_the_sequence_numbers() {
        let dir = std::env::temp_dir().join(format!("fs-sink-{}", std::process::id()));
        let path = dir.join("t.mcap");
        let mut s = Sink::create(&path, true, &BTreeMap::new()).expect("create");
        let schema = serde_json::json!({});
        let ch = s
            .add_channel(
                "/x",
                Schema::Json {
                    name: "x",
                    schema: &schema,
                },
                BTreeMap::new(),
            )
            .expect("channel");
        for seq in [0u64, 1, 2, 5, 6, 9] {
            s.write(ch, seq, seq * 1000, &serde_json::json!({"v": seq}))
                .expect("write");
        }
        let stats = s.finish().expect("finish");
        assert_eq!(
            (stats[0].messages, stats[0].gaps, stats[0].missing),
            (6, 2, 4)
        );
        let bytes = std::fs::read(&path).expect("read");
        let summary = mcap::Summary::read(&bytes)
            .expect("summary")
            .expect("present");
        assert_eq!(summary.stats.expect("stats").message_count, 6);
        let _ = std::fs::remove_dir_all(dir);
    }
}
