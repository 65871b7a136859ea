//! Smoke suite of the hardware-in-the-loop rig: proves that vcan0 and the
//! snd-aloop Loopback card work through the crate's own dependencies
//! (`socketcan` 4 and `alsa` 0.12) and through can-utils, before the real HIL
//! cases (the daemon against `sim-node`) rely on them.
//!
//! Every test is ignored: a plain `cargo test` on a machine without vcan
//! reports them as not run; `scripts/hil` runs them in the VM (or natively
//! with `--native`), one at a time (they share vcan0 and the card).
//! Each test uses its own CAN identifiers and kernel filters, so traffic from
//! elsewhere on the bus cannot make it pass or fail.
//!
//! Blocking reads carry generous deadlines only so that a broken rig fails
//! with a message instead of hanging; no test asserts anything about speed.

mod hil_support;

use alsa::pcm::{Access, Format, HwParams, PCM};
use alsa::{Direction, ValueOr};
use hil_support::{ChildGuard, LOOPBACK_CAPTURE, LOOPBACK_PLAYBACK, can_iface};
use socketcan::{
    CanErrorFrame, CanFilter, CanFrame, CanSocket, EmbeddedFrame, ExtendedId, Id, Socket,
    SocketOptions, StandardId, id::ERR_MASK_ALL,
};
use std::io::Read;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Deadline for one blocking read: only a hang guard.
const READ_GUARD: Duration = Duration::from_secs(10);

fn std_id(raw: u16) -> Id {
    Id::Standard(StandardId::new(raw).expect("an 11-bit identifier"))
}

/// Opens a socket on the rig's CAN interface that receives only `filters`.
fn open_filtered(filters: &[CanFilter]) -> CanSocket {
    let s = CanSocket::open(&can_iface()).expect("open the CAN interface");
    s.set_filters(filters).expect("set the kernel filter");
    s
}

fn read(s: &CanSocket) -> CanFrame {
    s.read_frame_timeout(READ_GUARD)
        .expect("a frame within the hang guard")
}

fn data_frame(id: Id, data: &[u8]) -> CanFrame {
    CanFrame::new(id, data).expect("a valid classic CAN frame")
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn vcan_frame_travels_between_two_sockets() {
    let rx = open_filtered(&[
        CanFilter::new(0x101, 0x7FF),
        CanFilter::new(0x1234_5678 | libc::CAN_EFF_FLAG, libc::CAN_EFF_MASK),
    ]);
    let tx = CanSocket::open(&can_iface()).expect("open the CAN interface");

    let sent = data_frame(std_id(0x101), &[1, 2, 3, 4, 5, 6, 7, 8]);
    tx.write_frame(&sent).expect("send a standard frame");
    let got = read(&rx);
    assert_eq!(got.id(), std_id(0x101));
    assert_eq!(got.data(), &[1, 2, 3, 4, 5, 6, 7, 8]);
    assert!(matches!(got, CanFrame::Data(_)), "{got:?}");

    let ext = Id::Extended(ExtendedId::new(0x1234_5678).expect("a 29-bit identifier"));
    tx.write_frame(&data_frame(ext, &[0xC0, 0xFF, 0xEE]))
        .expect("send an extended frame");
    let got = read(&rx);
    assert_eq!(got.id(), ext);
    assert_eq!(got.data(), &[0xC0, 0xFF, 0xEE]);
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn kernel_filter_drops_frames_outside_it() {
    let rx = open_filtered(&[CanFilter::new(0x202, 0x7FF)]);
    let tx = CanSocket::open(&can_iface()).expect("open the CAN interface");
    for (id, byte) in [(0x203, 0x01), (0x302, 0x02), (0x202, 0xAA)] {
        tx.write_frame(&data_frame(std_id(id), &[byte]))
            .expect("send");
    }
    // The frames are delivered in order, so the first one that passes the
    // filter is the last one sent: 0x203 and 0x302 were dropped.
    let got = read(&rx);
    assert_eq!(got.id(), std_id(0x202));
    assert_eq!(got.data(), &[0xAA]);

    // An empty filter list drops everything: a marker frame on a second,
    // unfiltered socket proves the frame was sent before we look.
    rx.set_filter_drop_all().expect("drop all");
    let marker = open_filtered(&[CanFilter::new(0x202, 0x7FF)]);
    tx.write_frame(&data_frame(std_id(0x202), &[0xBB]))
        .expect("send");
    assert_eq!(read(&marker).data(), &[0xBB]);
    let r = rx.read_frame_timeout(Duration::from_millis(200));
    assert!(r.is_err(), "a socket with no filters received {r:?}");
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn error_mask_selects_who_receives_error_frames() {
    let data_filter = [CanFilter::new(0x303, 0x7FF)];
    let with_errors = open_filtered(&data_filter);
    with_errors
        .set_error_mask(ERR_MASK_ALL)
        .expect("set the error-frame mask");
    assert_eq!(
        with_errors.error_mask().expect("read it back"),
        ERR_MASK_ALL
    );
    let without = open_filtered(&data_filter);
    without.set_error_filter_drop_all().expect("clear the mask");
    assert_eq!(without.error_mask().expect("read it back"), 0);

    // A controller-problem error frame (CAN_ERR_CRTL, rx warning), then a
    // data frame. vcan delivers the error frame like a driver would.
    let tx = CanSocket::open(&can_iface()).expect("open the CAN interface");
    let err =
        CanErrorFrame::new_error(libc::CAN_ERR_CRTL, &[0, 0x04]).expect("a valid error frame");
    tx.write_frame(&err).expect("send the error frame");
    tx.write_frame(&data_frame(std_id(0x303), &[0x33]))
        .expect("send the data frame");

    match read(&with_errors) {
        CanFrame::Error(e) => {
            assert_eq!(e.error_bits(), libc::CAN_ERR_CRTL);
            assert_eq!(e.data()[1], 0x04);
        }
        other => panic!("expected the error frame first, got {other:?}"),
    }
    assert_eq!(read(&with_errors).data(), &[0x33]);
    // The socket with an empty error mask skips the error frame.
    let got = read(&without);
    assert!(matches!(got, CanFrame::Data(_)), "{got:?}");
    assert_eq!(got.data(), &[0x33]);
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn cansend_reaches_a_socketcan_socket() {
    let rx = open_filtered(&[CanFilter::new(0x404, 0x7FF)]);
    let status = Command::new("cansend")
        .args([&can_iface(), "404#DEADBEEF"])
        .status()
        .expect("run cansend (can-utils)");
    assert!(status.success(), "cansend: {status}");
    let got = read(&rx);
    assert_eq!(got.id(), std_id(0x404));
    assert_eq!(got.data(), &[0xDE, 0xAD, 0xBE, 0xEF]);
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn candump_logs_a_socketcan_frame() {
    let iface = can_iface();
    let mut dump = ChildGuard::new(
        Command::new("candump")
            .args(["-L", "-n", "1", &format!("{iface},405:7FF")])
            .stdout(Stdio::piped())
            .spawn()
            .expect("run candump (can-utils)"),
    );
    // candump gives no sign that it has bound its socket, so send until it
    // has logged one frame (-n 1) and exited.
    let tx = CanSocket::open(&iface).expect("open the CAN interface");
    let frame = data_frame(std_id(0x405), &[0x11, 0x22, 0x33]);
    let guard = Instant::now() + READ_GUARD;
    let status = loop {
        tx.write_frame(&frame).expect("send");
        if let Some(s) = dump.child().try_wait().expect("poll candump") {
            break s;
        }
        assert!(Instant::now() < guard, "candump logged nothing");
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(status.success(), "candump: {status}");
    let mut log = String::new();
    dump.child()
        .stdout
        .take()
        .expect("piped stdout")
        .read_to_string(&mut log)
        .expect("read candump's output");
    // Log format: "(1700000000.123456) vcan0 405#112233"
    let line = log.lines().next().expect("one line");
    let fields: Vec<&str> = line.split_whitespace().collect();
    assert_eq!(fields.len(), 3, "{line:?}");
    assert!(
        fields[0].starts_with('(') && fields[0].ends_with(')'),
        "{line:?}"
    );
    assert_eq!(fields[1], iface);
    assert_eq!(fields[2], "405#112233");
}

const RATE_HZ: u32 = 48_000;
const CHANNELS: usize = 2;
const PERIOD_FRAMES: usize = 2_400;

/// Opens one side of the Loopback at 48 kHz, S16_LE, 2 channels,
/// interleaved, and checks the card accepted exactly that.
fn open_pcm(name: &str, dir: Direction) -> PCM {
    let pcm = PCM::new(name, dir, false).unwrap_or_else(|e| panic!("open {name}: {e}"));
    {
        let hw = HwParams::any(&pcm).expect("hw params");
        hw.set_access(Access::RWInterleaved).expect("interleaved");
        hw.set_format(Format::s16()).expect("S16_LE");
        hw.set_channels(CHANNELS as u32).expect("2 channels");
        hw.set_rate(RATE_HZ, ValueOr::Nearest).expect("48 kHz");
        // Large buffers: under TCG on a loaded host a thread may stall for
        // tens of milliseconds, and an xrun would fail this test for a
        // reason that has nothing to do with the rig.
        hw.set_period_size_near(PERIOD_FRAMES as alsa::pcm::Frames, ValueOr::Nearest)
            .expect("50 ms periods");
        hw.set_buffer_size_near(10 * PERIOD_FRAMES as alsa::pcm::Frames)
            .expect("500 ms buffer");
        pcm.hw_params(&hw)
            .unwrap_or_else(|e| panic!("apply hw params to {name}: {e}"));
    }
    {
        let hw = pcm.hw_params_current().expect("current hw params");
        assert_eq!(hw.get_rate().expect("rate"), RATE_HZ);
        assert_eq!(hw.get_channels().expect("channels"), CHANNELS as u32);
        assert_eq!(hw.get_format().expect("format"), Format::S16LE);
    }
    pcm
}

/// A stereo test signal, interleaved: every frame differs from its
/// neighbours, the left channel is positive and the right negative, so a
/// swapped, lost or repeated frame shows up in an exact comparison.
fn test_signal(frames: usize) -> Vec<i16> {
    let mut v = Vec::with_capacity(frames * CHANNELS);
    for i in 0..frames {
        let left = 100 + ((i * 7) % 10_000) as i16;
        let right = -(100 + ((i * 13) % 10_000) as i16);
        v.extend_from_slice(&[left, right]);
    }
    v
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn loopback_carries_stereo_s16_at_48khz_with_channel_0_left() {
    const FRAMES: usize = 12_000; // 0.25 s
    let signal = test_signal(FRAMES);
    // The capture side opens first and runs before anything is played, so
    // it sees silence, then the whole signal.
    let (ready_tx, ready_rx) = mpsc::channel();
    let capture = std::thread::spawn(move || {
        let pcm = open_pcm(LOOPBACK_CAPTURE, Direction::Capture);
        pcm.start().expect("start the capture");
        ready_tx.send(()).expect("the test waits for this");
        let io = pcm.io_i16().expect("i16 io");
        // Bounded by the audio clock: at most 5 s of audio in all.
        let limit = FRAMES + 5 * RATE_HZ as usize;
        let mut got: Vec<i16> = Vec::with_capacity(limit * CHANNELS);
        let mut chunk = [0i16; PERIOD_FRAMES * CHANNELS];
        let mut start: Option<usize> = None;
        while got.len() < limit * CHANNELS {
            assert!(
                pcm.wait(Some(READ_GUARD.as_millis() as u32))
                    .expect("wait for audio"),
                "no audio frames within the hang guard"
            );
            let n = io
                .readi(&mut chunk)
                .expect("capture (an overrun fails the test)");
            got.extend_from_slice(&chunk[..n * CHANNELS]);
            if start.is_none() {
                start = got.chunks(CHANNELS).position(|f| f != [0, 0]);
            }
            if let Some(s) = start {
                if got.len() >= (s + FRAMES) * CHANNELS {
                    return got[s * CHANNELS..(s + FRAMES) * CHANNELS].to_vec();
                }
            }
        }
        panic!("the signal did not arrive within 5 s of captured audio");
    });
    ready_rx.recv().expect("the capture thread started");

    let pcm = open_pcm(LOOPBACK_PLAYBACK, Direction::Playback);
    let io = pcm.io_i16().expect("i16 io");
    let silence = vec![0i16; 2 * PERIOD_FRAMES * CHANNELS];
    for block in [signal.as_slice(), silence.as_slice()] {
        let mut done = 0;
        while done < block.len() {
            let n = io
                .writei(&block[done..])
                .expect("play (an underrun fails the test)");
            done += n * CHANNELS;
        }
    }
    pcm.drain().expect("drain the playback");

    let got = capture.join().expect("the capture thread");
    let first_bad = got.iter().zip(&signal).position(|(a, b)| a != b);
    assert_eq!(
        first_bad,
        None,
        "captured audio differs from the played signal at sample {first_bad:?} \
         (frame {:?}, channel {:?})",
        first_bad.map(|i| i / CHANNELS),
        first_bad.map(|i| i % CHANNELS),
    );
    // Channel 0 is the left one: positive by construction.
    assert!(got.chunks(CHANNELS).all(|f| f[0] > 0 && f[1] < 0));
}
