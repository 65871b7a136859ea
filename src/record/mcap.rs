//! A small MCAP writer (format version 0, <https://mcap.dev/spec>):
//! unchunked messages, with a summary section (schemas, channels,
//! statistics) so readers can list channels and counts without a scan.
//!
//! Layout: magic, Header, Schema/Channel records, Message records (any
//! interleaving), DataEnd, summary (every Schema and Channel again, then
//! Statistics), Footer, magic. CRCs are written as 0 ("not computed"),
//! which the specification allows.
//!
//! Why not the `mcap` crate: it is not in this offline build's registry
//! mirror and brings `binrw`, `lz4`/`zstd` (C code) for chunk compression
//! the recorder does not need (audio is compressed by
//! `record::audio_codec`); an unchunked writer is ~150 lines. Python's
//! `mcap` reads the files in tests/it/record_mcap_python.rs.
//!
//! Invariants: every message refers to a channel written before it; the
//! writer reports every I/O error to its caller and writes nothing after
//! one (the file stays a valid prefix up to the failed record).

use std::collections::BTreeMap;
use std::io::Write;

/// The file's magic bytes (start and end).
pub(crate) const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Record opcodes.
pub(crate) mod op {
    /// Header.
    pub(crate) const HEADER: u8 = 0x01;
    /// Footer.
    pub(crate) const FOOTER: u8 = 0x02;
    /// Schema.
    pub(crate) const SCHEMA: u8 = 0x03;
    /// Channel.
    pub(crate) const CHANNEL: u8 = 0x04;
    /// Message.
    pub(crate) const MESSAGE: u8 = 0x05;
    /// Statistics.
    pub(crate) const STATISTICS: u8 = 0x0B;
    /// Data end.
    pub(crate) const DATA_END: u8 = 0x0F;
}

/// A schema: name, encoding (`jsonschema`, or empty for none) and text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Schema {
    /// Schema name, e.g. `foxglove.FrameTransform`.
    pub name: String,
    /// Schema encoding.
    pub encoding: String,
    /// Schema data.
    pub data: Vec<u8>,
}

/// A channel: topic, message encoding and schema (0 = none).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Channel {
    /// Topic, e.g. `/can/rx`.
    pub topic: String,
    /// Message encoding, e.g. `json`.
    pub message_encoding: String,
    /// Schema id; 0 means none.
    pub schema_id: u16,
}

fn put_str(b: &mut Vec<u8>, s: &str) {
    b.extend_from_slice(&(s.len() as u32).to_le_bytes());
    b.extend_from_slice(s.as_bytes());
}

fn schema_record(id: u16, s: &Schema) -> Vec<u8> {
    let mut b = Vec::with_capacity(16 + s.data.len());
    b.extend_from_slice(&id.to_le_bytes());
    put_str(&mut b, &s.name);
    put_str(&mut b, &s.encoding);
    b.extend_from_slice(&(s.data.len() as u32).to_le_bytes());
    b.extend_from_slice(&s.data);
    b
}

fn channel_record(id: u16, c: &Channel) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(&id.to_le_bytes());
    b.extend_from_slice(&c.schema_id.to_le_bytes());
    put_str(&mut b, &c.topic);
    put_str(&mut b, &c.message_encoding);
    b.extend_from_slice(&0u32.to_le_bytes()); // empty metadata map
    b
}

/// Writes one MCAP file.
#[derive(Debug)]
pub(crate) struct McapWriter<W: Write> {
    out: W,
    written: u64,
    schemas: Vec<Schema>,
    channels: Vec<Channel>,
    counts: BTreeMap<u16, u64>,
    seq: Vec<u32>,
    first_ns: u64,
    last_ns: u64,
    messages: u64,
}

impl<W: Write> McapWriter<W> {
    /// Starts a file: magic and header.
    pub(crate) fn new(out: W, library: &str) -> std::io::Result<Self> {
        let mut w = McapWriter {
            out,
            written: 0,
            schemas: Vec::new(),
            channels: Vec::new(),
            counts: BTreeMap::new(),
            seq: Vec::new(),
            first_ns: u64::MAX,
            last_ns: 0,
            messages: 0,
        };
        w.raw(MAGIC)?;
        let mut h = Vec::new();
        put_str(&mut h, "");
        put_str(&mut h, library);
        w.record(op::HEADER, &h)?;
        Ok(w)
    }

    fn raw(&mut self, b: &[u8]) -> std::io::Result<()> {
        self.out.write_all(b)?;
        self.written += b.len() as u64;
        Ok(())
    }

    fn record(&mut self, opcode: u8, content: &[u8]) -> std::io::Result<()> {
        let mut head = [0u8; 9];
        head[0] = opcode;
        head[1..].copy_from_slice(&(content.len() as u64).to_le_bytes());
        self.raw(&head)?;
        self.raw(content)
    }

    /// Bytes written so far.
    pub(crate) fn bytes_written(&self) -> u64 {
        self.written
    }

    /// Messages written so far.
    pub(crate) fn message_count(&self) -> u64 {
        self.messages
    }

    /// Adds a schema; returns its id (1, 2, …).
    pub(crate) fn add_schema(&mut self, s: Schema) -> std::io::Result<u16> {
        let id = self.schemas.len() as u16 + 1;
        self.record(op::SCHEMA, &schema_record(id, &s))?;
        self.schemas.push(s);
        Ok(id)
    }

    /// Adds a channel; returns its id (0, 1, …).
    pub(crate) fn add_channel(&mut self, c: Channel) -> std::io::Result<u16> {
        let id = self.channels.len() as u16;
        self.record(op::CHANNEL, &channel_record(id, &c))?;
        self.channels.push(c);
        self.seq.push(0);
        Ok(id)
    }

    /// Writes a message on `channel` at `log_time_ns` (also its publish time).
    pub(crate) fn message(
        &mut self,
        channel: u16,
        log_time_ns: u64,
        data: &[u8],
    ) -> std::io::Result<()> {
        let i = usize::from(channel);
        let Some(seq) = self.seq.get_mut(i) else {
            return Err(std::io::Error::other("message on an unknown channel"));
        };
        *seq += 1;
        let mut head = [0u8; 22];
        head[..2].copy_from_slice(&channel.to_le_bytes());
        head[2..6].copy_from_slice(&seq.to_le_bytes());
        head[6..14].copy_from_slice(&log_time_ns.to_le_bytes());
        head[14..22].copy_from_slice(&log_time_ns.to_le_bytes());
        let mut rec = [0u8; 9];
        rec[0] = op::MESSAGE;
        rec[1..].copy_from_slice(&((head.len() + data.len()) as u64).to_le_bytes());
        self.raw(&rec)?;
        self.raw(&head)?;
        self.raw(data)?;
        *self.counts.entry(channel).or_insert(0) += 1;
        self.messages += 1;
        self.first_ns = self.first_ns.min(log_time_ns);
        self.last_ns = self.last_ns.max(log_time_ns);
        Ok(())
    }

    /// Writes the data end, the summary and the footer; returns the sink.
    pub(crate) fn finish(mut self) -> std::io::Result<W> {
        self.record(op::DATA_END, &0u32.to_le_bytes())?;
        let summary_start = self.written;
        let schemas = std::mem::take(&mut self.schemas);
        for (i, s) in schemas.iter().enumerate() {
            self.record(op::SCHEMA, &schema_record(i as u16 + 1, s))?;
        }
        let channels = std::mem::take(&mut self.channels);
        for (i, c) in channels.iter().enumerate() {
            self.record(op::CHANNEL, &channel_record(i as u16, c))?;
        }
        let mut st = Vec::new();
        st.extend_from_slice(&self.messages.to_le_bytes());
        st.extend_from_slice(&(schemas.len() as u16).to_le_bytes());
        st.extend_from_slice(&(channels.len() as u32).to_le_bytes());
        st.extend_from_slice(&0u32.to_le_bytes()); // attachments
        st.extend_from_slice(&0u32.to_le_bytes()); // metadata
        st.extend_from_slice(&0u32.to_le_bytes()); // chunks
        let first = if self.messages == 0 { 0 } else { self.first_ns };
        st.extend_from_slice(&first.to_le_bytes());
        st.extend_from_slice(&self.last_ns.to_le_bytes());
        st.extend_from_slice(&((self.counts.len() * 10) as u32).to_le_bytes());
        for (ch, n) in &self.counts {
            st.extend_from_slice(&ch.to_le_bytes());
            st.extend_from_slice(&n.to_le_bytes());
        }
        self.record(op::STATISTICS, &st)?;
        let mut f = Vec::with_capacity(20);
        f.extend_from_slice(&summary_start.to_le_bytes());
        f.extend_from_slice(&0u64.to_le_bytes());
        f.extend_from_slice(&0u32.to_le_bytes());
        self.record(op::FOOTER, &f)?;
        self.raw(MAGIC)?;
        self.out.flush()?;
        Ok(self.out)
    }
}
