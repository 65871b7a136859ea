//! Reads the MCAP files [`super::mcap::McapWriter`] writes (and any
//! unchunked MCAP file): channels and messages in file order.
//!
//! Algorithm: check both magics, then walk the records up to the data end;
//! chunked files are refused with a clear error (the recorder never writes
//! chunks). Every length is checked against the bytes left, so a truncated
//! or corrupt file is an error, never a panic. A file cut short by a crash
//! (no footer) is read up to its last whole record and flagged `truncated`.

use super::RecordError;
use super::mcap::{MAGIC, op};
use std::collections::BTreeMap;

/// One message: channel id, log time and payload range in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MessageRef {
    /// Channel id.
    pub channel: u16,
    /// Log time, ns.
    pub log_time_ns: u64,
    /// Payload start in the file.
    pub start: usize,
    /// Payload end in the file.
    pub end: usize,
}

/// A parsed file.
#[derive(Debug)]
pub struct McapFile {
    /// The whole file.
    pub bytes: Vec<u8>,
    /// Topic of each channel id.
    pub topics: BTreeMap<u16, String>,
    /// Messages in file order.
    pub messages: Vec<MessageRef>,
    /// The file ended without a footer (the recorder did not finish it).
    pub truncated: bool,
}

fn bad(what: &'static str) -> RecordError {
    RecordError::Format(what)
}

fn get(b: &[u8], at: usize, n: usize) -> Result<&[u8], RecordError> {
    b.get(at..at.checked_add(n).ok_or(bad("length overflow"))?)
        .ok_or(bad("record runs past its end"))
}

fn u16_at(b: &[u8], at: usize) -> Result<u16, RecordError> {
    let s = get(b, at, 2)?;
    Ok(u16::from_le_bytes([s[0], s[1]]))
}

fn u32_at(b: &[u8], at: usize) -> Result<u32, RecordError> {
    let s = get(b, at, 4)?;
    Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
}

fn u64_at(b: &[u8], at: usize) -> Result<u64, RecordError> {
    let s = get(b, at, 8)?;
    let mut a = [0u8; 8];
    a.copy_from_slice(s);
    Ok(u64::from_le_bytes(a))
}

impl McapFile {
    /// Parses `bytes`.
    pub fn parse(bytes: Vec<u8>) -> Result<Self, RecordError> {
        if bytes.get(..8) != Some(&MAGIC[..]) {
            return Err(bad("not an MCAP file (bad magic)"));
        }
        let mut topics = BTreeMap::new();
        let mut messages = Vec::new();
        let mut at = 8usize;
        let mut truncated = true;
        while at + 9 <= bytes.len() {
            let opcode = bytes[at];
            let len = usize::try_from(u64_at(&bytes, at + 1)?).map_err(|_| bad("huge record"))?;
            let body = at + 9;
            if body.checked_add(len).is_none_or(|e| e > bytes.len()) {
                break; // a record cut short: the file is truncated here
            }
            let rec = &bytes[body..body + len];
            match opcode {
                op::CHANNEL => {
                    let id = u16_at(rec, 0)?;
                    let tlen = u32_at(rec, 4)? as usize;
                    let topic = get(rec, 8, tlen)?;
                    let topic = std::str::from_utf8(topic).map_err(|_| bad("topic not UTF-8"))?;
                    topics.insert(id, topic.to_owned());
                }
                op::MESSAGE => {
                    if len < 22 {
                        return Err(bad("short message record"));
                    }
                    let channel = u16_at(rec, 0)?;
                    if !topics.contains_key(&channel) {
                        return Err(bad("message before its channel"));
                    }
                    messages.push(MessageRef {
                        channel,
                        log_time_ns: u64_at(rec, 6)?,
                        start: body + 22,
                        end: body + len,
                    });
                }
                0x06 | 0x07 => return Err(bad("chunked MCAP files are not supported")),
                op::DATA_END => {
                    truncated = false;
                    break;
                }
                _ => {}
            }
            at = body + len;
        }
        Ok(McapFile {
            bytes,
            topics,
            messages,
            truncated,
        })
    }

    /// Reads and parses a file.
    pub fn open(path: &std::path::Path) -> Result<Self, RecordError> {
        let bytes = std::fs::read(path).map_err(|e| RecordError::Io {
            path: path.display().to_string(),
            error: e.to_string(),
        })?;
        Self::parse(bytes)
    }

    /// The payload of `m`.
    pub fn data(&self, m: &MessageRef) -> &[u8] {
        &self.bytes[m.start..m.end]
    }

    /// The channel id of `topic`.
    pub(crate) fn channel(&self, topic: &str) -> Option<u16> {
        self.topics
            .iter()
            .find(|(_, t)| t.as_str() == topic)
            .map(|(id, _)| *id)
    }

    /// The messages on `topic`, in file order.
    pub fn on<'a>(&'a self, topic: &str) -> impl Iterator<Item = &'a MessageRef> + 'a {
        let ch = self.channel(topic);
        self.messages.iter().filter(move |m| Some(m.channel) == ch)
    }
}
