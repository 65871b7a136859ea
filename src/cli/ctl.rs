//! `phonotaxis ctl`: the control-socket client, human-readable or `--json`.

use super::paths;
use crate::protocol::ctl::{LineFramer, Reply, Request, Value, parse_reply};
use anyhow::{Context as _, bail};
use serde_json::{Map, Value as Json};
use std::io::{Read as _, Write};
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

/// Arguments of `ctl`.
#[derive(Debug, clap::Args)]
pub(super) struct Args {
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
pub(super) enum CtlCommand {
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
        /// Dotted key, e.g. `controller.k_v` or `robot.ir_sensors[0].alpha`.
        key: String,
        /// New value (a number, true/false, or text); a negative number
        /// works as written: `ctl set localizer.reference_level_db -23.5`.
        #[arg(allow_hyphen_values = true)]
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
    /// Record the running daemon to MCAP (docs/recording.md).
    #[command(subcommand)]
    Record(RecordCommand),
}

/// `ctl record …`.
#[derive(Debug, clap::Subcommand)]
pub(super) enum RecordCommand {
    /// Start recording to NAME (a file name ending in .mcap) in the
    /// daemon's `telemetry.record_dir`; an existing file is refused.
    Start {
        /// File name, e.g. `kitchen-1.mcap`.
        name: String,
    },
    /// Stop recording and finish the file.
    Stop,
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
        CtlCommand::Record(RecordCommand::Start { name }) => {
            Request::RecordStart { name: name.clone() }
        }
        CtlCommand::Record(RecordCommand::Stop) => Request::RecordStop,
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

fn print_status(out: &mut dyn Write, m: &Map<String, Json>) -> std::io::Result<()> {
    let get = |k: &str| m.get(k).cloned().unwrap_or(Json::Null);
    let state = get("state");
    writeln!(out, "state:     {}", state.as_str().unwrap_or("?"))?;
    if let Some(f) = get("fault").as_str() {
        writeln!(out, "fault:     {f}")?;
    }
    let active = get("active_faults");
    if active.as_array().is_some_and(|a| !a.is_empty()) {
        writeln!(out, "active:    {active}")?;
    }
    let s = get("sound");
    writeln!(
        out,
        "sound:     bearing {}  distance {}  level {} (direct {})  confidence {}  valid {}",
        fmt_num(&s["bearing_deg"], " deg", 1),
        fmt_num(&s["distance_m"], " m", 2),
        fmt_num(&s["level_db"], " dB", 1),
        fmt_num(&s["direct_level_db"], " dB", 1),
        fmt_num(&s["confidence"], "", 2),
        s["valid"]
    )?;
    let w = get("wheels");
    writeln!(
        out,
        "wheels:    desired {} / {} rad/s  measured {} / {} rad/s",
        fmt_num(&w["desired_radps"][0], "", 2),
        fmt_num(&w["desired_radps"][1], "", 2),
        fmt_num(&w["measured_radps"][0], "", 2),
        fmt_num(&w["measured_radps"][1], "", 2)
    )?;
    let a = get("sensor_ages_s");
    writeln!(
        out,
        "ages:      infrared {}  encoders {} / {}  heartbeats {} / {}",
        fmt_num(&a["infrared"], " s", 3),
        fmt_num(&a["encoder_left"], " s", 3),
        fmt_num(&a["encoder_right"], " s", 3),
        fmt_num(&a["heartbeat_left"], " s", 3),
        fmt_num(&a["heartbeat_right"], " s", 3)
    )?;
    let l = get("loop");
    writeln!(
        out,
        "loop:      {} Hz  ticks {}  overruns {}  lateness p99 {}  max {}  SCHED_FIFO {}",
        fmt_num(&l["rate_hz"], "", 0),
        l["ticks"],
        l["overruns"],
        fmt_num(&l["lateness_p99_us"], " us", 0),
        fmt_num(&l["lateness_max_us"], " us", 0),
        l["sched_fifo"]
    )?;
    let c = get("can");
    writeln!(
        out,
        "can:       bus {}  rx {}  rejected {}  tx {}  dropped {}",
        c["bus"].as_str().unwrap_or("?"),
        c["frames_rx"],
        c["frames_rejected"],
        c["tx_frames"],
        c["tx_dropped"]
    )?;
    let au = get("audio");
    writeln!(
        out,
        "audio:     {}  periods {}  overruns {}",
        au["state"].as_str().unwrap_or("?"),
        au["periods"],
        au["overruns"]
    )?;
    writeln!(out, "uptime:    {}", fmt_num(&get("uptime_s"), " s", 0))
}

fn print_reply(out: &mut dyn Write, cmd: &CtlCommand, r: &Reply) -> std::io::Result<()> {
    match (cmd, r) {
        (CtlCommand::Status, Reply::Ok(m)) => print_status(out, m),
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
            writeln!(
                out,
                "ok{}{}",
                if fields.is_empty() { "" } else { ": " },
                fields.join(", ")
            )
        }
        (_, Reply::Error { message, .. }) => {
            // With stderr gone too there is nobody left to tell.
            let _ = writeln!(std::io::stderr(), "error: {message}");
            Ok(())
        }
    }
}

/// Sends the request and prints the reply; exit 1 when the daemon says no.
/// A reader that goes away (`ctl status | head -1`) ends the output
/// quietly: exit 0 once the request was answered, never a panic.
pub(super) fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let path = socket_path(args)?;
    let timeout = Duration::from_secs_f64(args.timeout.clamp(0.1, 3600.0));
    let mut conn = Conn::open(&path, timeout)?;
    let req = request(&args.request);
    let reply = match conn.send(&req) {
        Ok(()) => conn.next()?,
        // The daemon may have answered and closed before reading (a refused
        // connection): its message beats "Broken pipe".
        Err(e) => conn.next().map_err(|_| e)?,
    };
    let ok = reply.is_ok();
    let mut out = std::io::stdout().lock();
    match print_all(&mut out, args, &mut conn, &reply, ok) {
        Ok(()) => {}
        Err(e) if is_broken_pipe(&e) => return Ok(exit(ok)),
        Err(e) => return Err(e),
    }
    Ok(exit(ok))
}

fn exit(ok: bool) -> ExitCode {
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.downcast_ref::<std::io::Error>()
        .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
}

fn print_all(
    out: &mut dyn Write,
    args: &Args,
    conn: &mut Conn,
    reply: &Reply,
    ok: bool,
) -> anyhow::Result<()> {
    if args.json {
        write!(out, "{}", reply.to_line())?;
    } else {
        print_reply(out, &args.request, reply)?;
    }
    if let (CtlCommand::Subscribe { count, .. }, true) = (&args.request, ok) {
        let mut seen = 0u64;
        while count.is_none_or(|c| seen < c) {
            let line = conn.next()?;
            if args.json {
                write!(out, "{}", line.to_line())?;
            } else if let Reply::Ok(m) = &line {
                let s = &m["sound"];
                writeln!(
                    out,
                    "t {}  {}  bearing {}  distance {}  wheels {} / {} rad/s",
                    fmt_num(&m["t_s"], " s", 2),
                    m["state"].as_str().unwrap_or("?"),
                    fmt_num(&s["bearing_deg"], " deg", 1),
                    fmt_num(&s["distance_m"], " m", 2),
                    fmt_num(&m["wheels"]["desired_radps"][0], "", 2),
                    fmt_num(&m["wheels"]["desired_radps"][1], "", 2),
                )?;
            }
            out.flush()?;
            seen += 1;
        }
    }
    out.flush()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser as _;

    #[derive(Debug, clap::Parser)]
    struct Cli {
        #[command(subcommand)]
        cmd: CtlCommand,
    }

    #[test]
    fn negative_values_parse_as_written() {
        let c =
            Cli::try_parse_from(["ctl", "set", "localizer.reference_level_db", "-23.5"]).unwrap();
        let CtlCommand::Set { key, value } = c.cmd else {
            panic!("not a set: {c:?}");
        };
        assert_eq!(key, "localizer.reference_level_db");
        assert_eq!(Value::from_cli(&value), Value::Number(-23.5));
        let c = Cli::try_parse_from(["ctl", "set", "controller.k_v", "-1e-3"]).unwrap();
        assert!(matches!(c.cmd, CtlCommand::Set { value, .. } if value == "-1e-3"));
    }

    #[test]
    fn a_closed_stdout_is_no_error_for_the_printer() {
        struct Closed;
        impl Write for Closed {
            fn write(&mut self, _: &[u8]) -> std::io::Result<usize> {
                Err(std::io::ErrorKind::BrokenPipe.into())
            }
            fn flush(&mut self) -> std::io::Result<()> {
                Ok(())
            }
        }
        let e = print_reply(&mut Closed, &CtlCommand::Status, &Reply::ok(Map::new())).unwrap_err();
        assert!(is_broken_pipe(&e.into()));
    }
}
