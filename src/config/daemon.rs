//! Configuration sections of the daemon's I/O threads: audio capture, the
//! control loop and its safety timeouts, the control socket, start-up.

use super::{Validate, Validator};
use serde::{Deserialize, Serialize};

/// ALSA sample format of the capture stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum SampleFormat {
    /// Signed 16-bit little-endian.
    #[default]
    S16LE,
    /// Signed 32-bit little-endian (24-bit codecs deliver this).
    S32LE,
}

/// `[audio]`: the ALSA stereo capture stream. Channel 0 is the left
/// microphone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AudioConfig {
    /// ALSA PCM name: `default`, `hw:1,0`, `plughw:CARD=Loopback,DEV=1`, …
    pub device: String,
    /// Sample format.
    pub format: SampleFormat,
    /// Sample rate in Hz.
    pub rate_hz: u32,
    /// Period size in frames: the capture thread wakes once per period.
    pub period_frames: u32,
    /// Ring buffer size in frames (at least two periods).
    pub buffer_frames: u32,
    /// Longest wait between attempts to reopen a vanished device, seconds.
    pub reopen_backoff_max_s: f64,
}

impl Default for AudioConfig {
    fn default() -> Self {
        AudioConfig {
            device: "default".into(),
            format: SampleFormat::S16LE,
            rate_hz: 48_000,
            period_frames: 512,
            buffer_frames: 4096,
            reopen_backoff_max_s: 5.0,
        }
    }
}

impl Validate for AudioConfig {
    fn validate(&self, v: &mut Validator) {
        v.check(!self.device.is_empty(), "device", "must not be empty");
        v.int_range("rate_hz", self.rate_hz.into(), 8_000, 384_000);
        v.int_range("period_frames", self.period_frames.into(), 32, 65_536);
        v.check(
            self.buffer_frames >= 2 * self.period_frames,
            "buffer_frames",
            "must be at least two periods",
        );
        v.range(
            "reopen_backoff_max_s",
            self.reopen_backoff_max_s,
            0.01,
            600.0,
        );
    }
}

/// `[control]`: the fixed-rate control thread and the feedback timeouts that
/// put the robot into `fault`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlConfig {
    /// Control rate in Hz.
    pub rate_hz: f64,
    /// SCHED_FIFO priority of the control thread (1–99); 0 keeps the default
    /// scheduler.
    pub rt_priority: u8,
    /// Lock all memory (mlockall) at start-up when permitted.
    pub lock_memory: bool,
    /// Wake this many microseconds before each deadline and spin to it:
    /// trades CPU (about `wake_early_us / period`) for the kernel's wake-up
    /// latency, e.g. in a VM. 0 sleeps straight to the deadline.
    pub wake_early_us: u32,
    /// Infrared readings older than this are a fault, seconds.
    pub ir_timeout_s: f64,
    /// Encoder feedback older than this is a fault, seconds.
    pub encoder_timeout_s: f64,
    /// A driver heartbeat older than this is a fault, seconds.
    pub heartbeat_timeout_s: f64,
}

impl Default for ControlConfig {
    fn default() -> Self {
        ControlConfig {
            rate_hz: 200.0,
            rt_priority: 49,
            lock_memory: true,
            wake_early_us: 0,
            ir_timeout_s: 0.2,
            encoder_timeout_s: 0.1,
            heartbeat_timeout_s: 0.35,
        }
    }
}

impl Validate for ControlConfig {
    fn validate(&self, v: &mut Validator) {
        v.range("rate_hz", self.rate_hz, 10.0, 2_000.0);
        v.int_range("rt_priority", self.rt_priority.into(), 0, 99);
        v.int_range("wake_early_us", self.wake_early_us.into(), 0, 1_000);
        if f64::from(self.wake_early_us) * 1e-6 * self.rate_hz >= 0.5 {
            v.error("wake_early_us", "must be under half the control period");
        }
        v.range("ir_timeout_s", self.ir_timeout_s, 0.005, 10.0);
        v.range("encoder_timeout_s", self.encoder_timeout_s, 0.005, 10.0);
        v.range("heartbeat_timeout_s", self.heartbeat_timeout_s, 0.005, 10.0);
    }
}

/// `[socket]`: the control socket.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SocketConfig {
    /// Path of the Unix stream socket.
    pub path: String,
    /// File mode of the socket (TOML accepts `0o660`).
    pub mode: u32,
    /// Most clients served at once; more are refused with an error.
    pub max_clients: u32,
    /// A client that does not read its replies for this long is dropped, s.
    pub write_timeout_s: f64,
    /// A client that sends no complete request line for this long is
    /// dropped and frees its slot (subscribers are exempt), s.
    pub idle_timeout_s: f64,
}

impl Default for SocketConfig {
    fn default() -> Self {
        SocketConfig {
            path: "/run/phonotaxis/control.sock".into(),
            mode: 0o660,
            max_clients: 16,
            write_timeout_s: 2.0,
            idle_timeout_s: 60.0,
        }
    }
}

impl Validate for SocketConfig {
    fn validate(&self, v: &mut Validator) {
        v.check(!self.path.is_empty(), "path", "must not be empty");
        v.check(
            self.path.len() < 108,
            "path",
            "must be shorter than 108 bytes (sun_path)",
        );
        v.int_range("mode", self.mode.into(), 0, 0o777);
        v.int_range("max_clients", self.max_clients.into(), 1, 1024);
        v.range("write_timeout_s", self.write_timeout_s, 0.01, 600.0);
        v.range("idle_timeout_s", self.idle_timeout_s, 0.05, 86_400.0);
    }
}

/// `[daemon]`: start-up behaviour.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct DaemonConfig {
    /// Arm the wheels at launch. Off by default: the robot starts disarmed
    /// and moves only after `phonotaxis ctl start`.
    pub autostart: bool,
}

impl Validate for DaemonConfig {
    fn validate(&self, _v: &mut Validator) {}
}
