//! The SDO client (CiA 301 §7.2.4): expedited and segmented upload and
//! download to one node, as a sans-IO state machine.
//!
//! Algorithm: a transfer starts with [`SdoClient::download`] or
//! [`SdoClient::upload`], which return the first request frame. Every
//! frame from the node's SDO server goes to [`SdoClient::on_frame`], which
//! answers with the next request, completion or failure; [`SdoClient::poll`]
//! fails a transfer whose server has not answered within the timeout.
//! Values of up to 4 bytes go expedited; longer downloads go segmented
//! (7 bytes per segment, toggle bit starting at 0). An upload follows what
//! the server chooses (expedited or segmented). On a timeout or a protocol
//! error the client aborts the transfer on the bus (the returned frame).
//!
//! Invariants: pure (caller-given time), no allocation; at most one
//! transfer at a time; values longer than [`SDO_MAX_LEN`] are refused;
//! every failure names the node, the object and the reason.

use super::abort;
use super::error::CanopenError;
use super::nmt::{sdo_rx_id, sdo_tx_id};
use crate::clock::Time;
use crate::protocol::can::Frame;
use std::time::Duration;

/// Longest value the client transfers, bytes.
pub(crate) const SDO_MAX_LEN: usize = 64;

/// Command byte of an abort (both directions).
pub(crate) const CS_ABORT: u8 = 0x80;

/// What [`SdoClient::on_frame`] or [`SdoClient::poll`] asks of the caller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum SdoStep {
    /// Nothing to do (not an SDO answer of this node, or still waiting).
    Wait,
    /// Send this request; the transfer continues.
    Send(Frame),
    /// The transfer is complete; an upload's value is in the client's buffer.
    Done,
    /// The transfer failed; send `abort` if there is one.
    Failed {
        /// Why.
        error: CanopenError,
        /// The client's abort frame, when the client aborts.
        abort: Option<Frame>,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Idle,
    DownloadInit,
    DownloadSegment,
    UploadInit,
    UploadSegment,
}

/// The SDO client of one node. See the module documentation.
#[derive(Debug, Clone)]
pub(crate) struct SdoClient {
    node: u8,
    timeout: Duration,
    phase: Phase,
    index: u16,
    sub: u8,
    buf: [u8; SDO_MAX_LEN],
    len: usize,
    pos: usize,
    toggle: bool,
    deadline: Time,
}

/// A request frame with the multiplexer (index, sub-index) in bytes 1–3.
fn mux_frame(id: u16, cs: u8, index: u16, sub: u8, tail: [u8; 4]) -> Frame {
    let i = index.to_le_bytes();
    Frame::from_parts(
        id,
        8,
        [cs, i[0], i[1], sub, tail[0], tail[1], tail[2], tail[3]],
    )
}

/// The abort frame for `(index, sub)` with `code`, on identifier `id`.
pub(crate) fn encode_abort(id: u16, index: u16, sub: u8, code: u32) -> Frame {
    mux_frame(id, CS_ABORT, index, sub, code.to_le_bytes())
}

/// The next segment of `rest` on identifier `id` (both directions share
/// the layout): command byte `t n n n c` (toggle, unused bytes, last), up to
/// 7 data bytes. Returns the frame and the bytes it carries.
pub(crate) fn segment(id: u16, toggle: bool, rest: &[u8]) -> (Frame, usize) {
    let n = rest.len().min(7);
    let last = n == rest.len();
    let mut data = [0u8; 8];
    data[0] = (u8::from(toggle) << 4) | (((7 - n) as u8) << 1) | u8::from(last);
    data[1..=n].copy_from_slice(&rest[..n]);
    (Frame::from_parts(id, 8, data), n)
}

/// The multiplexer of an initiate or abort frame.
pub(crate) fn mux_of(d: &[u8; 8]) -> (u16, u8) {
    (u16::from_le_bytes([d[1], d[2]]), d[3])
}

impl SdoClient {
    /// An idle client for `node` with a per-answer `timeout`.
    pub(crate) fn new(node: u8, timeout: Duration) -> Self {
        SdoClient {
            node,
            timeout,
            phase: Phase::Idle,
            index: 0,
            sub: 0,
            buf: [0; SDO_MAX_LEN],
            len: 0,
            pos: 0,
            toggle: false,
            deadline: Time::ZERO,
        }
    }

    /// Whether a transfer is running.
    pub(crate) fn busy(&self) -> bool {
        self.phase != Phase::Idle
    }

    #[cfg(test)]
    /// The value of the last completed upload.
    pub(crate) fn data(&self) -> &[u8] {
        &self.buf[..self.len]
    }

    /// The last completed upload as a little-endian integer (first 4 bytes).
    pub(crate) fn data_u32(&self) -> u32 {
        let mut b = [0u8; 4];
        let n = self.len.min(4);
        b[..n].copy_from_slice(&self.buf[..n]);
        u32::from_le_bytes(b)
    }

    fn busy_error(&self, index: u16, sub: u8) -> CanopenError {
        CanopenError::SdoBusy {
            node: self.node,
            index,
            sub,
        }
    }

    /// Starts writing `value` to `(index, sub)`: the first request frame.
    pub(crate) fn download(
        &mut self,
        index: u16,
        sub: u8,
        value: &[u8],
        now: Time,
    ) -> Result<Frame, CanopenError> {
        if self.busy() {
            return Err(self.busy_error(index, sub));
        }
        if value.is_empty() || value.len() > SDO_MAX_LEN {
            return Err(CanopenError::SdoTooLong {
                node: self.node,
                index,
                sub,
                len: value.len() as u32,
            });
        }
        self.begin(index, sub, now);
        self.buf[..value.len()].copy_from_slice(value);
        self.len = value.len();
        self.phase = Phase::DownloadInit;
        let id = sdo_rx_id(self.node);
        if value.len() <= 4 {
            // ccs 1, n = 4 - len unused bytes, expedited, size indicated.
            let unused = (4 - value.len()) as u8;
            let mut tail = [0u8; 4];
            tail[..value.len()].copy_from_slice(value);
            Ok(mux_frame(id, 0x23 | (unused << 2), index, sub, tail))
        } else {
            let size = (value.len() as u32).to_le_bytes();
            Ok(mux_frame(id, 0x21, index, sub, size))
        }
    }

    /// Starts reading `(index, sub)`: the first request frame.
    pub(crate) fn upload(&mut self, index: u16, sub: u8, now: Time) -> Result<Frame, CanopenError> {
        if self.busy() {
            return Err(self.busy_error(index, sub));
        }
        self.begin(index, sub, now);
        self.phase = Phase::UploadInit;
        Ok(mux_frame(sdo_rx_id(self.node), 0x40, index, sub, [0; 4]))
    }

    fn begin(&mut self, index: u16, sub: u8, now: Time) {
        self.index = index;
        self.sub = sub;
        self.len = 0;
        self.pos = 0;
        self.toggle = false;
        self.deadline = now + self.timeout;
    }

    /// Fails a transfer whose answer is overdue at `now`.
    pub(crate) fn poll(&mut self, now: Time) -> SdoStep {
        if self.busy() && now >= self.deadline {
            let error = CanopenError::SdoTimeout {
                node: self.node,
                index: self.index,
                sub: self.sub,
            };
            return self.fail(error, abort::TIMED_OUT);
        }
        SdoStep::Wait
    }

    /// Gives up the running transfer (if any) without a frame.
    pub(crate) fn cancel(&mut self) {
        self.phase = Phase::Idle;
    }

    fn abort_frame(&self, code: u32) -> Frame {
        encode_abort(sdo_rx_id(self.node), self.index, self.sub, code)
    }

    /// Ends the transfer with `error`, aborting it on the bus with `code`.
    fn fail(&mut self, error: CanopenError, code: u32) -> SdoStep {
        let abort = Some(self.abort_frame(code));
        self.phase = Phase::Idle;
        SdoStep::Failed { error, abort }
    }

    fn protocol(&mut self, what: &'static str, code: u32) -> SdoStep {
        let error = CanopenError::SdoProtocol {
            node: self.node,
            index: self.index,
            sub: self.sub,
            what,
        };
        self.fail(error, code)
    }

    fn too_long(&mut self, len: u32) -> SdoStep {
        let error = CanopenError::SdoTooLong {
            node: self.node,
            index: self.index,
            sub: self.sub,
            len,
        };
        self.fail(error, abort::OUT_OF_MEMORY)
    }

    /// A frame received at `now`. Frames on other identifiers, and any
    /// frame while idle, are [`SdoStep::Wait`].
    pub(crate) fn on_frame(&mut self, f: &Frame, now: Time) -> SdoStep {
        if f.std_id() != Some(sdo_tx_id(self.node)) || f.is_remote() || !self.busy() {
            return SdoStep::Wait;
        }
        if f.payload().len() != 8 {
            return self.protocol("SDO answer is not 8 bytes", abort::BAD_COMMAND);
        }
        let d = f.data;
        let cs = d[0];
        if cs == CS_ABORT {
            let (index, sub) = mux_of(&d);
            if (index, sub) != (self.index, self.sub) {
                return self.protocol("abort for another object", abort::GENERAL);
            }
            self.phase = Phase::Idle;
            return SdoStep::Failed {
                error: CanopenError::SdoAbort {
                    node: self.node,
                    index,
                    sub,
                    code: u32::from_le_bytes([d[4], d[5], d[6], d[7]]),
                },
                abort: None,
            };
        }
        self.deadline = now + self.timeout;
        match self.phase {
            Phase::Idle => SdoStep::Wait,
            Phase::DownloadInit => self.on_download_init(&d),
            Phase::DownloadSegment => self.on_download_segment(cs),
            Phase::UploadInit => self.on_upload_init(&d),
            Phase::UploadSegment => self.on_upload_segment(&d),
        }
    }

    fn mux_matches(&self, d: &[u8; 8]) -> bool {
        mux_of(d) == (self.index, self.sub)
    }

    fn on_download_init(&mut self, d: &[u8; 8]) -> SdoStep {
        if d[0] != 0x60 {
            return self.protocol("expected an initiate-download answer", abort::BAD_COMMAND);
        }
        if !self.mux_matches(d) {
            return self.protocol("answer for another object", abort::GENERAL);
        }
        if self.len <= 4 {
            self.phase = Phase::Idle;
            return SdoStep::Done;
        }
        self.phase = Phase::DownloadSegment;
        SdoStep::Send(self.next_download_segment())
    }

    fn next_download_segment(&mut self) -> Frame {
        let (f, n) = segment(
            sdo_rx_id(self.node),
            self.toggle,
            &self.buf[self.pos..self.len],
        );
        self.pos += n;
        f
    }

    fn on_download_segment(&mut self, cs: u8) -> SdoStep {
        if cs & 0xE0 != 0x20 {
            return self.protocol("expected a download-segment answer", abort::BAD_COMMAND);
        }
        if (cs & 0x10 != 0) != self.toggle {
            return self.protocol("toggle bit not alternated", abort::TOGGLE_NOT_ALTERNATED);
        }
        self.toggle = !self.toggle;
        if self.pos == self.len {
            self.phase = Phase::Idle;
            return SdoStep::Done;
        }
        SdoStep::Send(self.next_download_segment())
    }

    fn on_upload_init(&mut self, d: &[u8; 8]) -> SdoStep {
        let cs = d[0];
        if cs & 0xE0 != 0x40 {
            return self.protocol("expected an initiate-upload answer", abort::BAD_COMMAND);
        }
        if !self.mux_matches(d) {
            return self.protocol("answer for another object", abort::GENERAL);
        }
        let expedited = cs & 0x02 != 0;
        let sized = cs & 0x01 != 0;
        if expedited {
            let n = if sized {
                4 - usize::from((cs >> 2) & 0x03)
            } else {
                4
            };
            self.buf[..n].copy_from_slice(&d[4..4 + n]);
            self.len = n;
            self.phase = Phase::Idle;
            return SdoStep::Done;
        }
        if sized {
            let size = u32::from_le_bytes([d[4], d[5], d[6], d[7]]);
            if size as usize > SDO_MAX_LEN {
                return self.too_long(size);
            }
        }
        self.phase = Phase::UploadSegment;
        SdoStep::Send(self.upload_segment_request())
    }

    fn upload_segment_request(&self) -> Frame {
        let cs = 0x60 | (u8::from(self.toggle) << 4);
        Frame::from_parts(sdo_rx_id(self.node), 8, [cs, 0, 0, 0, 0, 0, 0, 0])
    }

    fn on_upload_segment(&mut self, d: &[u8; 8]) -> SdoStep {
        let cs = d[0];
        if cs & 0xE0 != 0x00 {
            return self.protocol("expected an upload-segment answer", abort::BAD_COMMAND);
        }
        if (cs & 0x10 != 0) != self.toggle {
            return self.protocol("toggle bit not alternated", abort::TOGGLE_NOT_ALTERNATED);
        }
        let n = 7 - usize::from((cs >> 1) & 0x07);
        if self.len + n > SDO_MAX_LEN {
            return self.too_long((self.len + n) as u32);
        }
        self.buf[self.len..self.len + n].copy_from_slice(&d[1..=n]);
        self.len += n;
        self.toggle = !self.toggle;
        if cs & 0x01 != 0 {
            self.phase = Phase::Idle;
            return SdoStep::Done;
        }
        SdoStep::Send(self.upload_segment_request())
    }
}

#[cfg(test)]
#[path = "sdo_tests.rs"]
mod tests;
