//! The SDO server side (CiA 301 §7.2.4) over a caller's object dictionary:
//! what an emulated drive runs. Sans-IO.
//!
//! Algorithm: each request frame yields at most one answer frame. Expedited
//! downloads write at once; segmented downloads collect segments into a
//! buffer and write on the last one; uploads of up to 4 bytes go expedited,
//! longer ones segmented. A bad toggle, command or length aborts with the
//! matching CiA 301 code; an object the dictionary refuses aborts with the
//! dictionary's code.
//!
//! Invariants: pure, no allocation; one transfer at a time (a new initiate
//! replaces a running transfer, as most devices do).

use super::abort;
use super::nmt::{sdo_rx_id, sdo_tx_id};
use super::sdo::{CS_ABORT, SDO_MAX_LEN, encode_abort, mux_of, segment};
use crate::protocol::can::Frame;

/// The object dictionary an SDO server serves. Errors are CiA 301 abort
/// codes.
pub(crate) trait ObjectDictionary {
    /// Reads `(index, sub)` into `out`, returning its length.
    fn read(&self, index: u16, sub: u8, out: &mut [u8; SDO_MAX_LEN]) -> Result<usize, u32>;
    /// Writes `data` to `(index, sub)`.
    fn write(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), u32>;
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Idle,
    Downloading,
    Uploading,
}

/// The SDO server of one node.
#[derive(Debug, Clone)]
pub(crate) struct SdoServer {
    node: u8,
    phase: Phase,
    index: u16,
    sub: u8,
    buf: [u8; SDO_MAX_LEN],
    len: usize,
    pos: usize,
    toggle: bool,
}

impl SdoServer {
    /// An idle server for `node`.
    pub(crate) fn new(node: u8) -> Self {
        SdoServer {
            node,
            phase: Phase::Idle,
            index: 0,
            sub: 0,
            buf: [0; SDO_MAX_LEN],
            len: 0,
            pos: 0,
            toggle: false,
        }
    }

    fn answer(&self, data: [u8; 8]) -> Frame {
        Frame::from_parts(sdo_tx_id(self.node), 8, data)
    }

    fn abort(&mut self, index: u16, sub: u8, code: u32) -> Option<Frame> {
        self.phase = Phase::Idle;
        Some(encode_abort(sdo_tx_id(self.node), index, sub, code))
    }

    fn mux_answer(&self, cs: u8, tail: [u8; 4]) -> Frame {
        let i = self.index.to_le_bytes();
        self.answer([cs, i[0], i[1], self.sub, tail[0], tail[1], tail[2], tail[3]])
    }

    /// A frame from the client; the answer to send, if any.
    pub(crate) fn on_request(&mut self, f: &Frame, od: &mut dyn ObjectDictionary) -> Option<Frame> {
        if f.std_id() != Some(sdo_rx_id(self.node)) || f.is_remote() {
            return None;
        }
        if f.payload().len() != 8 {
            let (i, s) = (self.index, self.sub);
            return self.abort(i, s, abort::BAD_COMMAND);
        }
        let d = f.data;
        match d[0] >> 5 {
            1 => self.initiate_download(&d, od),
            0 => self.download_segment(&d, od),
            2 => self.initiate_upload(&d, od),
            3 => self.upload_segment(&d),
            4 if d[0] == CS_ABORT => {
                self.phase = Phase::Idle;
                None
            }
            _ => {
                let (i, s) = mux_of(&d);
                self.abort(i, s, abort::BAD_COMMAND)
            }
        }
    }

    fn initiate_download(&mut self, d: &[u8; 8], od: &mut dyn ObjectDictionary) -> Option<Frame> {
        let (index, sub) = mux_of(d);
        self.index = index;
        self.sub = sub;
        let cs = d[0];
        if cs & 0x02 != 0 {
            let n = if cs & 0x01 != 0 {
                4 - usize::from((cs >> 2) & 0x03)
            } else {
                4
            };
            self.phase = Phase::Idle;
            return match od.write(index, sub, &d[4..4 + n]) {
                Ok(()) => Some(self.mux_answer(0x60, [0; 4])),
                Err(code) => self.abort(index, sub, code),
            };
        }
        let size = u32::from_le_bytes([d[4], d[5], d[6], d[7]]);
        if cs & 0x01 != 0 && size as usize > SDO_MAX_LEN {
            return self.abort(index, sub, abort::OUT_OF_MEMORY);
        }
        self.phase = Phase::Downloading;
        self.len = 0;
        self.toggle = false;
        Some(self.mux_answer(0x60, [0; 4]))
    }

    fn download_segment(&mut self, d: &[u8; 8], od: &mut dyn ObjectDictionary) -> Option<Frame> {
        let (index, sub) = (self.index, self.sub);
        if self.phase != Phase::Downloading {
            return self.abort(index, sub, abort::BAD_COMMAND);
        }
        let cs = d[0];
        if (cs & 0x10 != 0) != self.toggle {
            return self.abort(index, sub, abort::TOGGLE_NOT_ALTERNATED);
        }
        let n = 7 - usize::from((cs >> 1) & 0x07);
        if self.len + n > SDO_MAX_LEN {
            return self.abort(index, sub, abort::OUT_OF_MEMORY);
        }
        self.buf[self.len..self.len + n].copy_from_slice(&d[1..=n]);
        self.len += n;
        let answer = self.answer([0x20 | (cs & 0x10), 0, 0, 0, 0, 0, 0, 0]);
        self.toggle = !self.toggle;
        if cs & 0x01 != 0 {
            self.phase = Phase::Idle;
            let value = self.buf;
            if let Err(code) = od.write(index, sub, &value[..self.len]) {
                return self.abort(index, sub, code);
            }
        }
        Some(answer)
    }

    fn initiate_upload(&mut self, d: &[u8; 8], od: &mut dyn ObjectDictionary) -> Option<Frame> {
        let (index, sub) = mux_of(d);
        self.index = index;
        self.sub = sub;
        let mut buf = [0u8; SDO_MAX_LEN];
        let n = match od.read(index, sub, &mut buf) {
            Ok(n) => n.min(SDO_MAX_LEN),
            Err(code) => return self.abort(index, sub, code),
        };
        if n <= 4 {
            self.phase = Phase::Idle;
            let mut tail = [0u8; 4];
            tail[..n].copy_from_slice(&buf[..n]);
            let cs = 0x43 | (((4 - n) as u8) << 2);
            return Some(self.mux_answer(cs, tail));
        }
        self.buf = buf;
        self.len = n;
        self.pos = 0;
        self.toggle = false;
        self.phase = Phase::Uploading;
        Some(self.mux_answer(0x41, (n as u32).to_le_bytes()))
    }

    fn upload_segment(&mut self, d: &[u8; 8]) -> Option<Frame> {
        let (index, sub) = (self.index, self.sub);
        if self.phase != Phase::Uploading {
            return self.abort(index, sub, abort::BAD_COMMAND);
        }
        if (d[0] & 0x10 != 0) != self.toggle {
            return self.abort(index, sub, abort::TOGGLE_NOT_ALTERNATED);
        }
        let (f, n) = segment(
            sdo_tx_id(self.node),
            self.toggle,
            &self.buf[self.pos..self.len],
        );
        self.pos += n;
        self.toggle = !self.toggle;
        if self.pos == self.len {
            self.phase = Phase::Idle;
        }
        Some(f)
    }
}
