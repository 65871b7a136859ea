//! Whole-process cost of `phonotaxis localize` (docs/benchmarks/localize.md):
//! CPU time and peak memory of the built binary on a long recording, as a
//! user runs it.
//!
//! Writes a stereo 16-bit 48 kHz WAV of `--seconds` (white noise from the
//! left, 12 samples ahead, with independent sensor noise; a 10 s segment
//! repeated, so that writing even an hour is quick), runs
//! `BIN localize FILE` with stdout to /dev/null `--runs` times, and prints
//! per run and as median, min and max the child's CPU time (user + system,
//! from `wait4`'s rusage) and its peak resident set (`ru_maxrss`), and the
//! CPU time as a multiple of real time. The file is deleted afterwards
//! (`--keep` keeps it). With `--stdin` the WAV is piped into
//! `BIN localize -` instead of read from the file.
//!
//! Run (after `cargo build --release`):
//!   cargo run --release --example localize_process -- --seconds 300 --runs 7
//!   cargo run --release --example localize_process -- --seconds 3600 --runs 3
//! Options: --bin PATH (default target/release/phonotaxis), --dir DIR
//! (default target/localize_process), --keep, --stdin, and any arguments
//! after `--` go to `localize`.

use phonotaxis::acoustics::signal::white_noise;
use std::io::Write;
use std::os::unix::process::ExitStatusExt;
use std::path::PathBuf;
use std::process::{Command, Stdio};

const FS: u32 = 48_000;

/// Writes the WAV header and `seconds` of audio to `w`.
fn write_wav(w: &mut impl Write, seconds: u64) -> std::io::Result<()> {
    let frames = seconds * u64::from(FS);
    let data = frames * 4;
    let riff = u32::try_from(36 + data).unwrap_or(u32::MAX);
    let data32 = u32::try_from(data).unwrap_or(u32::MAX);
    w.write_all(b"RIFF")?;
    w.write_all(&riff.to_le_bytes())?;
    w.write_all(b"WAVEfmt ")?;
    w.write_all(&16u32.to_le_bytes())?;
    w.write_all(&1u16.to_le_bytes())?;
    w.write_all(&2u16.to_le_bytes())?;
    w.write_all(&FS.to_le_bytes())?;
    w.write_all(&(FS * 4).to_le_bytes())?;
    w.write_all(&4u16.to_le_bytes())?;
    w.write_all(&16u16.to_le_bytes())?;
    w.write_all(b"data")?;
    w.write_all(&data32.to_le_bytes())?;
    // One 10 s segment: the left channel hears the source 12 samples first.
    let seg = 10 * FS as usize;
    let d = 12;
    let s = white_noise(1, seg + d, 0.1);
    let nl = white_noise(2, seg, 0.03);
    let nr = white_noise(3, seg, 0.03);
    let q = |v: f32| (v * 32_767.0).clamp(-32_768.0, 32_767.0) as i16;
    let mut bytes = Vec::with_capacity(seg * 4);
    for i in 0..seg {
        bytes.extend_from_slice(&q(s[i + d] + nl[i]).to_le_bytes());
        bytes.extend_from_slice(&q(s[i] + nr[i]).to_le_bytes());
    }
    let mut left = data as usize;
    while left > 0 {
        let n = left.min(bytes.len());
        w.write_all(&bytes[..n])?;
        left -= n;
    }
    w.flush()
}

struct Run {
    cpu_s: f64,
    max_rss_kib: i64,
}

/// Spawns `cmd` and waits for it with `wait4`, for its own rusage.
// The child is reaped by `wait4` below, not by `Child::wait`.
#[allow(clippy::zombie_processes)]
fn run_once(cmd: &mut Command, stdin_file: Option<&PathBuf>) -> Run {
    let stdin = match stdin_file {
        Some(p) => Stdio::from(std::fs::File::open(p).expect("open WAV")),
        None => Stdio::null(),
    };
    let child = cmd
        .stdin(stdin)
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("spawn phonotaxis");
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: `rusage` is plain data; zeroed is a valid value.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: `pid` is our child, not yet waited for; `status` and `ru` are
    // valid writable locations.
    let rc = unsafe { libc::wait4(pid, &mut status, 0, &mut ru) };
    assert_eq!(rc, pid, "wait4 failed");
    let st = std::process::ExitStatus::from_raw(status);
    assert!(st.success(), "phonotaxis localize failed: {st}");
    let t = |tv: libc::timeval| tv.tv_sec as f64 + tv.tv_usec as f64 * 1e-6;
    Run {
        cpu_s: t(ru.ru_utime) + t(ru.ru_stime),
        max_rss_kib: ru.ru_maxrss,
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn main() {
    let mut seconds = 300u64;
    let mut runs = 7usize;
    let mut bin = PathBuf::from("target/release/phonotaxis");
    let mut dir = PathBuf::from("target/localize_process");
    let (mut keep, mut stdin) = (false, false);
    let mut extra = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = || args.next().unwrap_or_else(|| panic!("{a} needs a value"));
        match a.as_str() {
            "--seconds" => seconds = val().parse().expect("--seconds S"),
            "--runs" => runs = val().parse().expect("--runs N"),
            "--bin" => bin = PathBuf::from(val()),
            "--dir" => dir = PathBuf::from(val()),
            "--keep" => keep = true,
            "--stdin" => stdin = true,
            "--" => extra.extend(args.by_ref()),
            other => panic!("unknown option {other}; see examples/localize_process.rs"),
        }
    }
    std::fs::create_dir_all(&dir).expect("create dir");
    let path = dir.join(format!("noise_{seconds}s.wav"));
    if !path.exists() {
        let f = std::fs::File::create(&path).expect("create WAV");
        write_wav(&mut std::io::BufWriter::with_capacity(1 << 20, f), seconds).expect("write WAV");
    }
    let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    println!(
        "# {} ({:.1} MB, {seconds} s), {runs} runs of {} localize {}{}",
        path.display(),
        size as f64 / 1e6,
        bin.display(),
        if stdin { "- < FILE" } else { "FILE" },
        if extra.is_empty() {
            String::new()
        } else {
            format!(" {}", extra.join(" "))
        }
    );
    let (mut cpu, mut rss) = (Vec::new(), Vec::new());
    for i in 0..runs {
        let mut cmd = Command::new(&bin);
        cmd.arg("localize");
        if stdin {
            cmd.arg("-");
        } else {
            cmd.arg(&path);
        }
        cmd.args(&extra);
        let r = run_once(&mut cmd, stdin.then_some(&path));
        println!(
            "run {i}: CPU {:.3} s ({:.0}× real time), peak RSS {:.1} MiB",
            r.cpu_s,
            seconds as f64 / r.cpu_s,
            r.max_rss_kib as f64 / 1024.0
        );
        cpu.push(r.cpu_s);
        rss.push(r.max_rss_kib as f64 / 1024.0);
    }
    let m = median(&mut cpu);
    println!(
        "# CPU time: median {m:.3} s = {:.0}× real time (min {:.3}, max {:.3}); peak RSS: max {:.1} MiB (median {:.1})",
        seconds as f64 / m,
        cpu[0],
        cpu[cpu.len() - 1],
        rss.iter().copied().fold(0.0, f64::max),
        median(&mut rss)
    );
    if !keep {
        let _ = std::fs::remove_file(&path);
    }
}
