//! `phonotaxis ctl`: the control-socket client, human-readable or `--json`.

use super::paths;
use crate::protocol::ctl::{LineFramer, Reply, Request, Value, parse_reply};
use anyhow::{Context as _, bail};
use serde_json::{Map, Value as Json};
use std::io::{Read as _, Write as _};
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

/// Arguments of `ctl`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Socket path (default: $PHONOTAXIS_SOCKET, the `[socket] path` of
    /// --config, /run/phonotaxis/control.sock, then the per-user socket).
    #[arg(long, short)]
    pub socket: Option<PathBuf>,
    /// Configuration file whose `[socket] path` to use.
    #[arg(long, short)]
    pub config: Option<PathBuf>,
    /// Print the daemon's JSON replies as they are.
    #[arg(long)]
    pub json: bool,
    /// Seconds to wait for a reply.
    #[arg(long, default_value_t = 5.0)]
    pub timeout: f64,
    #[command(subcommand)]
    pub request: CtlCommand,
}

/// A request to the daemon.
#[derive(Debug, clap::Subcommand)]
pub enum CtlCommand {
    /// State, fault reason, sound estimate, sensor ages, timing, counters.
    Status,
    /// Arm: the wheels may move.
    Start,
    /// Ramp to zero and disarm.
    Stop,
    /// Zero at once (latched until start).
    Estop,
    /// Read a tuning value, e.g. `controller.k_v`.
    Get {
        /// Dotted key.
        key: String,
    },
    /// Change a tuning value; applied at the next control tick.
    Set {
        /// Dotted key.
        key: String,
        /// New value (a number, true/false, or text).
        value: String,
    },
    /// Re-read the configuration file.
    Reload,
    /// Write the current tuning back to the configuration file.
    Save,
    /// Stream telemetry.
    Subscribe {
        /// Lines per second.
        #[arg(long, default_value_t = 2.0)]
        rate: f64,
        /// Stop after this many lines (default: until interrupted).
        #[arg(long)]
        count: Option<u64>,
    },
}

fn socket_path(args: &Args) -> anyhow::Result<PathBuf> {
    if let Some(s) = &args.socket {
        return Ok(s.clone());
    }
    if let Some(s) = std::env::var_os("PHONOTAXIS_SOCKET") {
        return Ok(PathBuf::from(s));
    }
    if let Some(c) = paths::config_file(args.config.as_deref()) {
        if args.config.is_some() {
            return Ok(PathBuf::from(
                crate::config::Config::from_file(&c)?.socket.path,
            ));
        }
    }
    let system = PathBuf::from(crate::config::SocketConfig::default().path);
    if system.exists() {
        return Ok(system);
    }
    Ok(paths::user_socket())
}

fn request(cmd: &CtlCommand) -> Request {
    match cmd {
        CtlCommand::Status => Request::Status,
        CtlCommand::Start => Request::Start,
        CtlCommand::Stop => Request::Stop,
        CtlCommand::Estop => Request::Estop,
        CtlCommand::Get { key } => Request::Get { key: key.clone() },
        CtlCommand::Set { key, value } => Request::Set {
            key: key.clone(),
            value: Value::from_cli(value),
        },
        CtlCommand::Reload => Request::Reload,
        CtlCommand::Save => Request::Save,
        CtlCommand::Subscribe { rate, .. } => Request::Subscribe { rate_hz: *rate },
    }
}

/// A line-oriented connection to the daemon.
struct Conn {
    stream: UnixStream,
    framer: LineFramer,
    buf: Vec<u8>,
    pending: Vec<u8>,
}

impl Conn {
    fn open(path: &Path, timeout: Duration) -> anyhow::Result<Conn> {
        let stream = UnixStream::connect(path).with_context(|| {
            format!(
                "cannot connect to {} (is `phonotaxis run` running?)",
                path.display()
            )
        })?;
        stream.set_read_timeout(Some(timeout))?;
        stream.set_write_timeout(Some(timeout))?;
        Ok(Conn {
            stream,
            framer: LineFramer::new(),
            buf: vec![0; 8192],
            pending: Vec::new(),
        })
    }

    fn send(&mut self, req: &Request) -> anyhow::Result<()> {
        self.stream.write_all(req.to_line().as_bytes())?;
        Ok(())
    }

    fn next(&mut self) -> anyhow::Result<Reply> {
        loop {
            let mut input = &self.pending[..];
            let line = self
                .framer
                .next_line(&mut input)
                .map(|r| r.map(<[u8]>::to_vec));
            let used = self.pending.len() - input.len();
            self.pending.drain(..used);
            match line {
                Some(Ok(line)) => return Ok(parse_reply(&line)?),
                Some(Err(e)) => bail!("reply from the daemon: {e}"),
                None => {}
            }
            let n = self
                .stream
                .read(&mut self.buf)
                .context("waiting for the daemon's reply")?;
            if n == 0 {
                bail!("the daemon closed the connection");
            }
            self.pending.extend_from_slice(&self.buf[..n]);
        }
    }
}

fn fmt_num(v: &Json, unit: &str, digits: usize) -> String {
    match v.as_f64() {
        Some(x) => format!("{x:.digits$}{unit}"),
        None => "-".into(),
    }
}

fn print_status(m: &Map<String, Json>) {
    let get = |k: &str| m.get(k).cloned().unwrap_or(Json::Null);
    let state = get("state");
    println!("state:     {}", state.as_str().unwrap_or("?"));
    if let Some(f) = get("fault").as_str() {
        println!("fault:     {f}");
    }
    let active = get("active_faults");
    if active.as_array().is_some_and(|a| !a.is_empty()) {
        println!("active:    {active}");
    }
    let s = get("sound");
    println!(
        "sound:     bearing {}  distance {}  level {}  confidence {}  valid {}",
        fmt_num(&s["bearing_deg"], " deg", 1),
        fmt_num(&s["distance_m"], " m", 2),
        fmt_num(&s["level_db"], " dB", 1),
        fmt_num(&s["confidence"], "", 2),
        s["valid"]
    );
    let w = get("wheels");
    println!(
        "wheels:    desired {} / {} rad/s  measured {} / {} rad/s",
        fmt_num(&w["desired_radps"][0], "", 2),
        fmt_num(&w["desired_radps"][1], "", 2),
        fmt_num(&w["measured_radps"][0], "", 2),
        fmt_num(&w["measured_radps"][1], "", 2)
    );
    let a = get("sensor_ages_s");
    println!(
        "ages:      infrared {}  encoders {} / {}  heartbeats {} / {}",
        fmt_num(&a["infrared"], " s", 3),
        fmt_num(&a["encoder_left"], " s", 3),
        fmt_num(&a["encoder_right"], " s", 3),
        fmt_num(&a["heartbeat_left"], " s", 3),
        fmt_num(&a["heartbeat_right"], " s", 3)
    );
    let l = get("loop");
    println!(
        "loop:      {} Hz  ticks {}  overruns {}  lateness p99 {}  max {}  SCHED_FIFO {}",
        fmt_num(&l["rate_hz"], "", 0),
        l["ticks"],
        l["overruns"],
        fmt_num(&l["lateness_p99_us"], " us", 0),
        fmt_num(&l["lateness_max_us"], " us", 0),
        l["sched_fifo"]
    );
    let c = get("can");
    println!(
        "can:       bus {}  rx {}  rejected {}  tx {}  dropped {}",
        c["bus"].as_str().unwrap_or("?"),
        c["frames_rx"],
        c["frames_rejected"],
        c["tx_frames"],
        c["tx_dropped"]
    );
    let au = get("audio");
    println!(
        "audio:     {}  periods {}  overruns {}",
        au["state"].as_str().unwrap_or("?"),
        au["periods"],
        au["overruns"]
    );
    println!("uptime:    {}", fmt_num(&get("uptime_s"), " s", 0));
}

fn print_reply(cmd: &CtlCommand, r: &Reply) {
    match (cmd, r) {
        (CtlCommand::Status, Reply::Ok(m)) => print_status(m),
        (_, Reply::Ok(m)) => {
            let fields: Vec<String> = m
                .iter()
                .filter(|(k, _)| k.as_str() != "ok")
                .map(|(k, v)| {
                    format!(
                        "{k} {}",
                        v.as_str().map_or_else(|| v.to_string(), str::to_owned)
                    )
                })
                .collect();
            println!(
                "ok{}{}",
                if fields.is_empty() { "" } else { ": " },
                fields.join(", ")
            );
        }
        (_, Reply::Error { message, .. }) => eprintln!("error: {message}"),
    }
}

/// Sends the request and prints the reply; exit 1 when the daemon says no.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let path = socket_path(args)?;
    let timeout = Duration::from_secs_f64(args.timeout.clamp(0.1, 3600.0));
    let mut conn = Conn::open(&path, timeout)?;
    let req = request(&args.request);
    conn.send(&req)?;
    let reply = conn.next()?;
    let ok = reply.is_ok();
    if args.json {
        print!("{}", reply.to_line());
    } else {
        print_reply(&args.request, &reply);
    }
    if let (CtlCommand::Subscribe { count, .. }, true) = (&args.request, ok) {
        let mut seen = 0u64;
        while count.is_none_or(|c| seen < c) {
            let line = conn.next()?;
            if args.json {
                print!("{}", line.to_line());
            } else if let Reply::Ok(m) = &line {
                let s = &m["sound"];
                println!(
                    "t {}  {}  bearing {}  distance {}  wheels {} / {} rad/s",
                    fmt_num(&m["t_s"], " s", 2),
                    m["state"].as_str().unwrap_or("?"),
                    fmt_num(&s["bearing_deg"], " deg", 1),
                    fmt_num(&s["distance_m"], " m", 2),
                    fmt_num(&m["wheels"]["desired_radps"][0], "", 2),
                    fmt_num(&m["wheels"]["desired_radps"][1], "", 2),
                );
            }
            seen += 1;
        }
    }
    std::io::stdout().flush()?;
    Ok(if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
