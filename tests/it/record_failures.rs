//! The recorder fails alone. An unwritable path, a writer that
//! fails mid-file (disk full) and a stuck writer stop or thin the
//! recording with a clear message and counted drops; the taps on the
//! real-time threads never wait and never allocate.

#![allow(clippy::unwrap_used)]

use phonotaxis::clock::Time;
use phonotaxis::daemon::logic::control::ControlStatus;
use phonotaxis::daemon::logic::sensors::SensorSnapshot;
use phonotaxis::daemon::logic::state::Faults;
use phonotaxis::pilot::PilotStatus;
use phonotaxis::protocol::can::{Frame, FrameBatch};
use phonotaxis::record::recorder::{RecorderOptions, RecorderStats, file_sink, spawn_recorder};
use phonotaxis::record::tap::{AudioFormat, CanEvent};
use phonotaxis::record::{Recorder, TickRecord};
use phonotaxis::rt::alloc_count::count_allocations;
use std::io::Write;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

fn tick(i: u64) -> TickRecord {
    let status = ControlStatus {
        t: Time::from_nanos(i * 5_000_000),
        tick: i,
        ..ControlStatus::default()
    };
    TickRecord {
        now: status.t,
        command: None,
        tx_failed: false,
        extra_faults: Faults::NONE,
        port_replaced: false,
        config_changed: false,
        sensors: SensorSnapshot::default(),
        estimate_t: None,
        status,
        pilot: PilotStatus::default(),
        frames: FrameBatch::default(),
    }
}

fn recorder(open: phonotaxis::record::recorder::OpenSink) -> Recorder {
    spawn_recorder(
        RecorderOptions {
            max_file_bytes: 1 << 40,
            open,
            live: None,
        },
        Arc::new(RecorderStats::default()),
    )
    .unwrap()
}

fn wait_for(what: &str, f: impl Fn() -> bool) {
    let end = Instant::now() + Duration::from_secs(10);
    while !f() {
        assert!(Instant::now() < end, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn an_unwritable_path_is_a_clear_error_and_nothing_is_queued() {
    let mut rec = recorder(file_sink());
    let st = Arc::clone(rec.control.stats());
    rec.control
        .start("/proc/no/such/dir/run.mcap".into(), None)
        .unwrap();
    wait_for("the error", || st.info().error.is_some());
    let e = st.info().error.unwrap();
    assert!(e.contains("/proc/no/such/dir/run.mcap"), "{e}");
    assert!(e.contains("stopped"), "{e}");
    assert!(!st.recording.load(Ordering::SeqCst));
    // The taps keep working, record nothing, drop nothing.
    for i in 0..1000 {
        rec.tick.push(&tick(i), None);
    }
    assert_eq!(st.dropped.get(), 0);
}

/// Accepts `left` bytes, then fails like a full disk.
struct FailAfter {
    left: usize,
}

impl Write for FailAfter {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        if b.len() > self.left {
            return Err(std::io::Error::from_raw_os_error(libc::ENOSPC));
        }
        self.left -= b.len();
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[test]
fn a_writer_failing_mid_file_stops_the_recording_not_the_caller() {
    let mut rec = recorder(Box::new(|_| Ok(Box::new(FailAfter { left: 20_000 }))));
    let st = Arc::clone(rec.control.stats());
    rec.control
        .start("/virtual/full.mcap".into(), None)
        .unwrap();
    wait_for("the start", || st.recording.load(Ordering::SeqCst));
    let mut i = 0;
    while st.info().error.is_none() {
        rec.tick.push(&tick(i), None);
        i += 1;
        if i % 64 == 0 {
            std::thread::sleep(Duration::from_millis(1));
        }
        assert!(i < 1_000_000, "the writer never failed");
    }
    let e = st.info().error.unwrap();
    assert!(
        e.contains("/virtual/full.mcap") && e.contains("stopped"),
        "{e}"
    );
    assert!(!st.recording.load(Ordering::SeqCst));
    assert!(st.bytes.get() <= 20_000, "{} bytes counted", st.bytes.get());
}

/// After the first `free` bytes, hangs for a second (a stalled mount),
/// then fails.
struct Stuck {
    free: usize,
}

impl Write for Stuck {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        if b.len() > self.free {
            std::thread::sleep(Duration::from_secs(1));
            return Err(std::io::Error::from_raw_os_error(libc::EIO));
        }
        self.free -= b.len();
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[test]
fn a_stuck_writer_drops_and_counts_and_the_taps_never_allocate() {
    let mut rec = recorder(Box::new(|_| Ok(Box::new(Stuck { free: 8_000 }))));
    let st = Arc::clone(rec.control.stats());
    rec.control
        .start("/virtual/stuck.mcap".into(), None)
        .unwrap();
    wait_for("the start", || st.recording.load(Ordering::SeqCst));
    let frame = Frame::standard(0x101, &[1, 2, 3]).unwrap();
    let samples = vec![7i16; 1024];
    let ((), allocations) = count_allocations(|| {
        for i in 0..10_000u64 {
            let t = Time::from_nanos(i);
            rec.can.push(CanEvent::Rx(frame, t));
            rec.tick.push(&tick(i), None);
            if i % 20 == 0 {
                let w = samples.iter().map(|&s| i32::from(s));
                rec.audio.block(t, AudioFormat::I16, samples.len(), w);
            }
        }
    });
    assert_eq!(allocations, 0, "the taps allocated");
    // 10 000 events into rings of 4096 and 256 behind a stuck writer.
    assert!(st.dropped.get() > 5_000, "{} dropped", st.dropped.get());
}
