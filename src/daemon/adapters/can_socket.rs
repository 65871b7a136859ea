//! SocketCAN: the real [`CanTx`] and [`CanRx`] on a Linux CAN interface.
//!
//! Purpose: the thin adapter between the pure codecs' [`Frame`] and the
//! kernel. Two raw sockets on the same interface:
//! - the receive socket has kernel filters for our identifiers only, the
//!   error-frame mask set to [`errframe::RECOMMENDED_ERR_MASK`] (bus-off,
//!   restart, controller state, transceiver and TX timeout arrive as error
//!   frames; per-frame bus errors, protocol violations, lost arbitration
//!   and missing ACKs, which can flood, do not), `SO_TIMESTAMPNS` for the
//!   kernel's arrival time, and a read timeout so its thread can notice a
//!   shutdown;
//! - the transmit socket receives nothing (drop-all filter) and is
//!   non-blocking with a small send buffer: when the queue is full
//!   (`ENOBUFS`/`EAGAIN`) the frame is dropped and counted, so a stale
//!   setpoint is never queued behind the bus.
//!
//! Invariants: `send` never blocks and never allocates; `recv` returns only
//! classic frames in the kernel's `can_id` layout (flags included), dated on
//! the caller's monotonic clock.

use crate::clock::{Clock, Time};
use crate::daemon::adapters::can::{CanIoError, CanRx, CanTx};
use crate::protocol::can::{Frame, errframe};
use socketcan::{CanFilter, CanFrame, CanSocket, EmbeddedFrame, Socket, SocketOptions};
use std::time::{Duration, SystemTime};

/// The error classes the receive socket subscribes to.
pub(crate) const RX_ERR_MASK: u32 = errframe::RECOMMENDED_ERR_MASK;

fn io_err(interface: &str, what: &'static str, e: std::io::Error) -> CanIoError {
    CanIoError::from_io(interface, what, e)
}

/// The receiving socket.
pub struct SocketCanRx {
    socket: CanSocket,
    interface: String,
}

/// The transmitting socket.
pub(crate) struct SocketCanTx {
    socket: CanSocket,
    interface: String,
}

impl std::fmt::Debug for SocketCanRx {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "SocketCanRx({})", self.interface)
    }
}

impl std::fmt::Debug for SocketCanTx {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "SocketCanTx({})", self.interface)
    }
}

/// Opens the receive socket with kernel filters `(id, mask)` for our frames.
pub fn open_rx(
    interface: &str,
    filters: &[(u32, u32)],
    poll: Duration,
) -> Result<SocketCanRx, CanIoError> {
    let socket = CanSocket::open(interface).map_err(|e| io_err(interface, "open", e))?;
    let filters: Vec<CanFilter> = filters
        .iter()
        .map(|&(id, mask)| CanFilter::new(id, mask))
        .collect();
    socket
        .set_filters(&filters)
        .map_err(|e| io_err(interface, "set filters", e))?;
    drain_unfiltered(&socket).map_err(|e| io_err(interface, "drain", e))?;
    socket
        .set_error_filter(RX_ERR_MASK)
        .map_err(|e| io_err(interface, "set error mask", e))?;
    socket
        .set_recv_timestamp(true)
        .map_err(|e| io_err(interface, "enable timestamps", e))?;
    socket
        .set_read_timeout(poll)
        .map_err(|e| io_err(interface, "set read timeout", e))?;
    Ok(SocketCanRx {
        socket,
        interface: interface.to_owned(),
    })
}

/// Discards what the kernel queued between `bind` (inside
/// `CanSocket::open`) and `set_filters`: in that window the socket receives
/// every frame on the bus, whatever its identifier. Dropping those is
/// safe at open time (nothing has been delivered yet) and keeps the
/// receive counters and the recording tap free of frames the filter
/// would have refused.
fn drain_unfiltered(socket: &CanSocket) -> std::io::Result<()> {
    socket.set_nonblocking(true)?;
    // Until the queue is empty (WouldBlock); ENETDOWN and friends end it
    // too, and the first real receive reports them.
    while socket.read_frame().is_ok() {}
    socket.set_nonblocking(false)
}

impl SocketCanRx {
    /// The error-frame mask the kernel applies to this socket
    /// (`CAN_RAW_ERR_FILTER`, read back with `getsockopt`).
    pub fn error_mask(&self) -> std::io::Result<u32> {
        use std::os::fd::AsRawFd;
        let mut mask: u32 = 0;
        let mut len = std::mem::size_of::<u32>() as libc::socklen_t;
        // SAFETY: getsockopt on our own open socket, writing at most `len`
        // bytes into a u32 that lives across the call.
        let rc = unsafe {
            libc::getsockopt(
                self.socket.as_raw_fd(),
                libc::SOL_CAN_RAW,
                libc::CAN_RAW_ERR_FILTER,
                (&raw mut mask).cast(),
                &mut len,
            )
        };
        if rc == 0 {
            Ok(mask)
        } else {
            Err(std::io::Error::last_os_error())
        }
    }
}

/// Opens the transmit socket.
pub(crate) fn open_tx(interface: &str) -> Result<SocketCanTx, CanIoError> {
    let socket = CanSocket::open(interface).map_err(|e| io_err(interface, "open", e))?;
    socket
        .set_filter_drop_all()
        .map_err(|e| io_err(interface, "drop-all filter", e))?;
    socket
        .set_error_filter_drop_all()
        .map_err(|e| io_err(interface, "error mask", e))?;
    // A few frames of socket buffer: the kernel's own minimum applies.
    socket
        .as_raw_socket()
        .set_send_buffer_size(4096)
        .map_err(|e| io_err(interface, "send buffer", e))?;
    socket
        .set_nonblocking(true)
        .map_err(|e| io_err(interface, "non-blocking", e))?;
    Ok(SocketCanTx {
        socket,
        interface: interface.to_owned(),
    })
}

fn to_frame(f: &CanFrame) -> Frame {
    let payload = f.data();
    let mut data = [0u8; 8];
    let n = payload.len().min(8);
    data[..n].copy_from_slice(&payload[..n]);
    Frame {
        id: socketcan::Frame::id_word(f),
        len: n as u8,
        data,
    }
}

fn to_can(f: &Frame) -> Option<CanFrame> {
    let id = f.std_id()?;
    let id = socketcan::StandardId::new(id)?;
    CanFrame::new(id, f.payload())
}

impl CanTx for SocketCanTx {
    fn send(&mut self, frame: &Frame) -> Result<(), CanIoError> {
        let Some(f) = to_can(frame) else {
            return Err(CanIoError::Unencodable);
        };
        match self.socket.write_frame(&f) {
            Ok(()) => Ok(()),
            Err(e) => Err(io_err(&self.interface, "send", e)),
        }
    }
}

impl CanRx for SocketCanRx {
    fn recv(&mut self, clock: &dyn Clock) -> Result<Option<(Frame, Time)>, CanIoError> {
        match self.socket.read_frame_with_timestamp() {
            Ok((f, stamp)) => {
                let now = clock.now();
                // The kernel dates frames on the wall clock; move the age to
                // our monotonic clock.
                let age = SystemTime::now()
                    .duration_since(stamp)
                    .unwrap_or(Duration::ZERO);
                let t = Time::from_nanos(now.as_nanos().saturating_sub(age.as_nanos() as u64));
                Ok(Some((to_frame(&f), t)))
            }
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock
                        | std::io::ErrorKind::TimedOut
                        | std::io::ErrorKind::Interrupted
                ) =>
            {
                Ok(None)
            }
            Err(e) => Err(io_err(&self.interface, "receive", e)),
        }
    }
}
