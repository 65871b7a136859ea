//! Test support: the whole daemon in-process on an in-memory CAN bus, with a
//! thread that plays the motor drivers and the infrared node.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use phonotaxis::clock::{Clock, MonotonicClock, Time};
use phonotaxis::config::Config;
use phonotaxis::daemon::adapters::can::{CanRx, CanTx, MemoryBus, MemoryRx, MemoryTx};
use phonotaxis::daemon::adapters::notify::Notifier;
use phonotaxis::daemon::run::{Backend, RunOptions, run};
use phonotaxis::daemon::threads::audio::{AudioBlock, AudioError, AudioSource};
use phonotaxis::protocol::can::{
    CanConfig, DeviceCodec, DriverCommand, DriverState, DriverStatus, WheelSide, WireIrReading,
    WireMode,
};
use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// A silent microphone pair in real time: 10 ms blocks of zeros.
struct Silence {
    buf: Vec<i16>,
    next: Option<Time>,
}

impl AudioSource for Silence {
    fn sample_rate_hz(&self) -> u32 {
        48_000
    }
    fn read(&mut self, clock: &dyn Clock) -> Result<(AudioBlock<'_>, Time), AudioError> {
        let t = self.next.unwrap_or_else(|| clock.now());
        clock.sleep_until(t + Duration::from_millis(10));
        self.next = Some(t + Duration::from_millis(10));
        Ok((AudioBlock::I16(&self.buf), t))
    }
}

/// A setpoint as the drivers decoded it: (mode, left, right).
pub type Setpoint = (WireMode, f64, f64);

/// What the fake devices saw and do.
#[derive(Default)]
pub struct Devices {
    /// Setpoints received, decoded: (mode, left, right).
    pub setpoints: Mutex<Vec<Setpoint>>,
    /// Stop sending infrared frames.
    pub mute_ir: AtomicBool,
    /// Frames received that did not decode.
    pub garbage_rx: AtomicU64,
}

/// A running daemon.
pub struct Daemon {
    pub socket: PathBuf,
    pub config_path: PathBuf,
    pub devices: Arc<Devices>,
    pub shutdown: Arc<AtomicBool>,
    pub inject: Arc<Mutex<Option<MemoryTx>>>,
    thread: Option<std::thread::JoinHandle<Result<(), String>>>,
    devices_thread: Option<std::thread::JoinHandle<()>>,
    _dir: tempfile::TempDir,
}

fn device_thread(
    mut from_daemon: MemoryRx,
    to_daemon: &Mutex<Option<MemoryTx>>,
    devices: &Devices,
    stop: &AtomicBool,
) {
    let dev = DeviceCodec::from_config(&CanConfig::default()).unwrap();
    let clock = MonotonicClock;
    let mut counter = 0u8;
    let mut next = clock.now();
    loop {
        let stopping = stop.load(Ordering::Relaxed);
        next = next + Duration::from_millis(10);
        clock.sleep_until(next);
        while let Some(f) = from_daemon.try_recv() {
            match dev.decode_command(&f) {
                Ok(Some(DriverCommand::Setpoint {
                    mode,
                    left_radps,
                    right_radps,
                    ..
                })) => devices
                    .setpoints
                    .lock()
                    .unwrap()
                    .push((mode, left_radps, right_radps)),
                Ok(_) => {}
                Err(_) => {
                    devices.garbage_rx.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
        if stopping {
            return;
        }
        counter = counter.wrapping_add(1);
        let mut g = to_daemon.lock().unwrap();
        let Some(tx) = g.as_mut() else { continue };
        for side in WheelSide::BOTH {
            let _ = tx.send(&dev.encode_encoder(side, 0.0, 0.0, counter).unwrap());
            let st = DriverStatus {
                state: DriverState::Disarmed,
                errors: 0,
                supply_v: Some(24.0),
                temperature_c: Some(30.0),
                counter: Some(counter),
                last_setpoint_counter: None,
                cia402_state: None,
            };
            let _ = tx.send(&dev.encode_status(side, &st).unwrap());
        }
        if !devices.mute_ir.load(Ordering::Relaxed) {
            let _ = tx.send(
                &dev.encode_ir(0, &[WireIrReading::NoTarget; 4], counter)
                    .unwrap(),
            );
        }
    }
}

/// Fast enough for tests, slow enough to be real: `write_timeout_s` short.
pub const CONFIG: &str = "# test config\n[control]\nrate_hz = 200.0\n# generous: the fake devices share two loaded cores with the build\nir_timeout_s = 0.5\nencoder_timeout_s = 0.5\nheartbeat_timeout_s = 1.0\nrt_priority = 0\nlock_memory = false\n\n[controller]\n# the gain\nk_v = 5.0\n\n[socket]\nmax_clients = 4\nwrite_timeout_s = 0.3\n";

/// Appended to [`CONFIG`] by the tests whose oracle is "nothing moved":
/// the fake audio is silent, and the shipped pilot moves without sound on
/// purpose (it looks round on the spot after `start`, then searches), so
/// those two switches are off there. Everything else stays shipped.
pub const STILL_WITHOUT_SOUND: &str =
    "\n[pilot.scan]\nlook_s = 0.0\n\n[pilot.search]\nenabled = false\n";

/// What [`Daemon::stop_full`] returns.
pub struct Stopped {
    /// The daemon's result.
    pub result: Result<(), String>,
    /// Setpoints the drivers saw.
    pub setpoints: Vec<Setpoint>,
    /// The directory of the socket and the config file, still there.
    pub dir: tempfile::TempDir,
}

impl Daemon {
    pub fn start() -> Daemon {
        Daemon::start_with(CONFIG, |_| {})
    }

    /// A daemon on a config file holding `text`, running with `overrides`
    /// applied on top of it (as the command line or the simulator do).
    pub fn start_with(text: &str, overrides: impl FnOnce(&mut Config)) -> Daemon {
        let dir = tempfile::tempdir().unwrap();
        let socket = dir.path().join("ctl.sock");
        let config_path = dir.path().join("phonotaxis.toml");
        std::fs::write(&config_path, text).unwrap();
        let mut config = Config::from_file(&config_path).unwrap();
        config.socket.path = socket.display().to_string();
        overrides(&mut config);
        let (daemon_tx, from_daemon) = MemoryBus::link(256, Duration::from_millis(5));
        let (to_daemon, daemon_rx) = MemoryBus::link(1024, Duration::from_millis(5));
        let inject = Arc::new(Mutex::new(Some(to_daemon)));
        let devices = Arc::new(Devices::default());
        let stop_devices = Arc::new(AtomicBool::new(false));
        let devices_thread = {
            let (inject, devices, stop) = (
                Arc::clone(&inject),
                Arc::clone(&devices),
                Arc::clone(&stop_devices),
            );
            std::thread::spawn(move || device_thread(from_daemon, &inject, &devices, &stop))
        };
        let mut ports = Some((daemon_rx, daemon_tx));
        let backend = Backend {
            open_audio: Box::new(|| {
                Ok(Box::new(Silence {
                    buf: vec![0; 960],
                    next: None,
                }) as Box<dyn AudioSource>)
            }),
            open_can: Box::new(move || match ports.take() {
                Some((rx, tx)) => Ok((
                    Box::new(rx) as Box<dyn CanRx>,
                    Box::new(tx) as Box<dyn CanTx>,
                )),
                None => Err(phonotaxis::daemon::adapters::can::CanIoError::Closed),
            }),
            emergency_tx: None,
        };
        let shutdown = Arc::new(AtomicBool::new(false));
        let opts = RunOptions {
            config,
            config_path: Some(config_path.clone()),
            clock: Arc::new(MonotonicClock),
            notifier: Arc::new(Notifier::disabled()),
        };
        let sd = Arc::clone(&shutdown);
        let thread = std::thread::spawn(move || {
            let r = run(&opts, backend, &sd, |_, _| {}).map_err(|e| e.to_string());
            stop_devices.store(true, Ordering::Relaxed);
            r
        });
        let d = Daemon {
            socket,
            config_path,
            devices,
            shutdown,
            inject,
            thread: Some(thread),
            devices_thread: Some(devices_thread),
            _dir: dir,
        };
        d.wait_for_socket();
        d
    }

    fn wait_for_socket(&self) {
        for _ in 0..500 {
            if UnixStream::connect(&self.socket).is_ok() {
                // Let the daemon see this probe close, so that it holds no
                // slot when a test counts them.
                std::thread::sleep(Duration::from_millis(50));
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        panic!("daemon socket never appeared");
    }

    pub fn client(&self) -> Client {
        Client::connect(&self.socket)
    }

    /// Control ticks run so far (`status` → `loop.ticks`).
    pub fn ticks(&self) -> u64 {
        self.client().request(r#"{"cmd":"status"}"#)["loop"]["ticks"]
            .as_u64()
            .expect("status has loop.ticks")
    }

    /// Waits until at least `n` more control ticks have run.
    pub fn wait_ticks(&self, n: u64) {
        let t0 = self.ticks();
        while self.ticks() < t0 + n {
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Waits until `cond` holds on a status reply, up to `secs`.
    pub fn wait_status(
        &self,
        secs: f64,
        cond: impl Fn(&serde_json::Value) -> bool,
    ) -> serde_json::Value {
        let mut c = self.client();
        let end = std::time::Instant::now() + Duration::from_secs_f64(secs);
        loop {
            let s = c.request(r#"{"cmd":"status"}"#);
            if cond(&s) {
                return s;
            }
            assert!(
                std::time::Instant::now() < end,
                "condition not met; last status: {s}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// `start`, retried while a transient fault (the fake devices late on
    /// a loaded machine) refuses it; panics after `secs`.
    pub fn start_robot(&self, c: &mut Client, secs: f64) -> serde_json::Value {
        let end = std::time::Instant::now() + Duration::from_secs_f64(secs);
        loop {
            let r = c.request(r#"{"cmd":"start"}"#);
            if r["ok"] == true {
                return r;
            }
            assert!(std::time::Instant::now() < end, "start refused: {r}");
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Stops the daemon like SIGTERM would and returns its result.
    pub fn stop(self) -> (Result<(), String>, Vec<Setpoint>) {
        let s = self.stop_full();
        (s.result, s.setpoints)
    }

    /// [`Daemon::stop`], keeping the directory for a look at what is left.
    pub fn stop_full(mut self) -> Stopped {
        self.shutdown.store(true, Ordering::SeqCst);
        let result = self.thread.take().unwrap().join().unwrap();
        self.devices_thread.take().unwrap().join().unwrap();
        let setpoints = std::mem::take(&mut *self.devices.setpoints.lock().unwrap());
        Stopped {
            result,
            setpoints,
            dir: self._dir,
        }
    }
}

/// A line client.
pub struct Client {
    pub stream: UnixStream,
    reader: BufReader<UnixStream>,
}

impl Client {
    /// A client that has not sent anything (for holding a slot).
    pub fn idle(path: &Path) -> UnixStream {
        UnixStream::connect(path).unwrap()
    }

    pub fn connect(path: &Path) -> Client {
        let stream = UnixStream::connect(path).unwrap();
        stream
            .set_read_timeout(Some(Duration::from_secs(5)))
            .unwrap();
        let reader = BufReader::new(stream.try_clone().unwrap());
        Client { stream, reader }
    }

    /// A connection the daemon admitted as a client, not an overflow
    /// refusal: retried for up to `within` while the daemon still counts
    /// connections that just closed against `max_clients` (it frees their
    /// slots asynchronously, later on a loaded machine).
    pub fn connect_admitted(path: &Path, within: Duration) -> Client {
        let end = std::time::Instant::now() + within;
        loop {
            let mut c = Client::connect(path);
            let r = c.request(r#"{"cmd":"status"}"#);
            if r["code"] != "too_many_clients" {
                return c;
            }
            assert!(
                std::time::Instant::now() < end,
                "still too many clients after {within:?}: {r}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    pub fn send_raw(&mut self, bytes: &[u8]) {
        self.stream.write_all(bytes).unwrap();
    }

    pub fn read_reply(&mut self) -> serde_json::Value {
        let mut line = String::new();
        self.reader.read_line(&mut line).unwrap();
        serde_json::from_str(&line).unwrap_or_else(|e| panic!("bad reply {line:?}: {e}"))
    }

    pub fn request(&mut self, line: &str) -> serde_json::Value {
        self.send_raw(line.as_bytes());
        self.send_raw(b"\n");
        self.read_reply()
    }
}
