//! Sound localization: bearing ψ and distance r_d of the source from the two
//! microphones (the paper, section 3.1, eqs. 5–8).
//!
//! Purpose: the pure DSP core between the audio capture and the controller.
//! It is fed interleaved stereo samples (channel 0 = LEFT microphone) with a
//! caller-given timestamp and hands out one [`Estimate`] per analysis hop.
//!
//! Algorithm, per hop (each step in its own file):
//! 1. The newest `frame_samples` of each channel are analysed every
//!    `hop_samples` ([`Localizer::push_f32`] and friends); non-finite or
//!    absurd samples are zeroed and taint the frames that hold them.
//! 2. Level ([`level`]): mean of the two channels' levels, dB re full scale.
//! 3. Correlation over the lags the geometry allows, `|τ| ≤ d_m/v_s` plus a
//!    margin: band-limited GCC-PHAT with recursively averaged spectra and
//!    minimum-phase equalization of each channel (`gcc_phat.rs`,
//!    `equalize.rs`; the default), or the paper's normalized
//!    cross-correlation, eqs. 6–7 (`ncc.rs`).
//! 4. Peak and sub-sample refinement ([`peak`]; GCC-PHAT adds a Newton step
//!    on the band-limited correlation): `t_l`, positive when the LEFT
//!    microphone hears the sound first.
//! 5. Bearing, eq. 5: `ψ = asin(clamp(v_s·t_l/d_m, −1, 1))`, positive on the
//!    left (ROS REP-103).
//! 6. Gate ([`gate`]): non-finite input, silence, a faded level, low
//!    interaural coherence (Faller and Merimaa's cue selection, against a
//!    chance level) or a peak outside the geometry make the estimate
//!    invalid; an invalid estimate must never steer the robot.
//! 7. Optional smoothing of ψ and of the level ([`smooth`]); distance by
//!    eq. 8 from a calibration pair ([`level::distance_m`]), applied to the
//!    level of the direct sound alone by default: the level lowered by the
//!    share of the power that GCC-PHAT's spectra say is diffuse
//!    ([`direct`]), or to the total level (`direct_sound_distance = false`,
//!    the paper's).
//!
//! Invariants: no I/O, no clock, no locks; every buffer is allocated in
//! [`Localizer::new`] and the push path allocates nothing (proved by
//! `tests/it/localize_alloc.rs`); every number in an [`Estimate`] is finite.
//! Latency: an estimate describes the frame centred at [`Estimate::t`],
//! `frame_samples/2` samples before the newest sample it used; the averaged
//! spectra remember the last `averaging_s` (0.1 s) on top of that, and
//! smoothing adds its own time constant.

mod config;
mod direct;
mod equalize;
mod fastmath;
pub(crate) mod gate;
mod gcc_phat;
mod kernels;
pub(crate) mod level;
mod ncc;
#[cfg(target_arch = "aarch64")]
mod neon;
pub(crate) mod peak;
#[cfg(test)]
mod simd_reference;
pub(crate) mod smooth;

pub use config::{LocalizerConfig, Method};
pub use gate::InvalidReason;

use crate::clock::Time;
use crate::config::{FieldError, Validate, Validator};
use gate::Gate;
use gcc_phat::GccPhat;
use kernels::energy;
use ncc::Ncc;
use smooth::Ema;

/// Samples beyond this magnitude are treated as corrupt (like NaN).
const MAX_SAMPLE: f32 = 1e6;

/// Why a [`Localizer`] could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LocalizeError {
    /// A configuration value is out of range.
    #[error("invalid [localizer] configuration: {}", crate::config::join_field_errors(.0))]
    Config(Vec<FieldError>),
    /// The configuration does not fit the sample rate.
    #[error("[localizer] does not fit {sample_rate_hz} Hz audio: {reason}")]
    SampleRate {
        /// The sample rate.
        sample_rate_hz: u32,
        /// What does not fit.
        reason: String,
    },
}

/// One analysis hop's result. `Copy`, so a triple buffer can hand it from
/// the audio thread to the control thread.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// The instant the estimate describes: the centre of its analysis frame
    /// (the caller's clock, via the `t_first` given to `push_*`).
    pub t: Time,
    /// Interaural time difference `t_l`, seconds; positive when the LEFT
    /// microphone hears the sound first.
    pub itd_s: f64,
    /// Bearing ψ (eq. 5), radians, positive on the left; smoothed when
    /// `bearing_smoothing_s > 0` (invalid hops do not update the filter and
    /// report the raw value).
    pub bearing_rad: f64,
    /// Mean of the two channels' levels, dB re full scale; smoothed when
    /// `level_smoothing_s > 0`.
    pub level_db: f64,
    /// Distance r_d by eq. 8 from the calibration pair; `None` without
    /// calibration or when the hop is silent.
    pub distance_m: Option<f64>,
    /// Normalised height of the correlation peak, `[0, 1]`.
    pub confidence: f64,
    /// Interaural coherence in the estimated direction, `[0, 1]`.
    pub coherence: f64,
    /// The share of the band's power that is direct sound from the
    /// estimated direction, `[0, 1]`; 1 unless `direct_sound_distance` is
    /// on.
    pub direct_fraction: f64,
    /// Whether the estimate may steer the robot.
    pub valid: bool,
    /// Why it may not (`None` exactly when `valid`).
    pub invalid_reason: Option<InvalidReason>,
}

enum Engine {
    Gcc(Box<GccPhat>),
    Ncc(Box<Ncc>),
}

impl std::fmt::Debug for Engine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Engine::Gcc(g) => g.fmt(f),
            Engine::Ncc(n) => n.fmt(f),
        }
    }
}

/// The streaming localizer. Build it once per stream; feed it samples.
#[derive(Debug)]
pub struct Localizer {
    fs: f64,
    n: usize,
    hop: usize,
    max_lag: usize,
    /// `v_s / (d_m · f_s)`: lag in samples → `sin ψ`.
    sin_per_lag: f64,
    gate: Gate,
    /// Averaging factor per hop.
    alpha: f64,
    /// Recursive average of the frame energy (mean of the channels).
    energy_avg: f64,
    /// Hops analysed since the last reset.
    hops: u64,
    reference: Option<(f64, f64)>,
    engine: Engine,
    frame_l: Vec<f32>,
    frame_r: Vec<f32>,
    stage_l: Vec<f32>,
    stage_r: Vec<f32>,
    staged: usize,
    seen: u64,
    tainted_until: u64,
    corr: Vec<f32>,
    bearing_filter: Ema,
    level_filter: Ema,
}

impl Localizer {
    /// A localizer for `sample_rate_hz` audio under `cfg`.
    pub fn new(cfg: &LocalizerConfig, sample_rate_hz: u32) -> Result<Self, LocalizeError> {
        let mut v = Validator::default();
        cfg.validate(&mut v);
        let errors = v.into_errors();
        if !errors.is_empty() {
            return Err(LocalizeError::Config(errors));
        }
        let misfit = |reason: String| LocalizeError::SampleRate {
            sample_rate_hz,
            reason,
        };
        if !(1_000..=1_000_000).contains(&sample_rate_hz) {
            return Err(misfit("the sample rate must be 1 kHz to 1 MHz".into()));
        }
        let fs = f64::from(sample_rate_hz);
        let n = cfg.frame_samples as usize;
        let hop = cfg.hop_samples as usize;
        let speed = cfg.speed_of_sound();
        let geometric = cfg.mic_spacing_m / speed * fs;
        let max_lag = geometric.ceil() as usize + cfg.lag_margin_samples as usize;
        if 2 * max_lag + 2 > n / 2 {
            return Err(misfit(format!(
                "lags of ±{max_lag} samples (d_m/v_s plus margin) need frames of at least {} samples",
                4 * max_lag + 4
            )));
        }
        let alpha = if cfg.averaging_s > 0.0 {
            1.0 - (-(hop as f64) / (fs * cfg.averaging_s)).exp()
        } else {
            1.0
        };
        let Built {
            engine,
            values_per_frame,
            frame_spacing,
        } = Built::new(cfg, fs, geometric, max_lag, alpha).map_err(misfit)?;
        // The averaging factor per independent frame.
        let step = (hop as f64).max(frame_spacing);
        let alpha_independent = if cfg.averaging_s > 0.0 {
            1.0 - (-step / (fs * cfg.averaging_s)).exp()
        } else {
            1.0
        };
        Ok(Localizer {
            fs,
            n,
            hop,
            max_lag,
            sin_per_lag: speed / (cfg.mic_spacing_m * fs),
            gate: Gate {
                noise_floor_db: cfg.noise_floor_db,
                max_fade_db: cfg.max_fade_db,
                min_coherence: cfg.min_coherence,
                coherence_sigmas: cfg.coherence_sigmas,
                values_per_frame,
                alpha_independent,
                independent_per_hop: (hop as f64 / frame_spacing).min(1.0),
            },
            alpha,
            energy_avg: 0.0,
            hops: 0,
            reference: cfg
                .reference_level_db
                .map(|l| (l, cfg.reference_distance_m)),
            engine,
            frame_l: vec![0.0; n],
            frame_r: vec![0.0; n],
            stage_l: vec![0.0; hop],
            stage_r: vec![0.0; hop],
            staged: 0,
            seen: 0,
            tainted_until: 0,
            corr: vec![0.0; 2 * max_lag + 1],
            bearing_filter: Ema::new(cfg.bearing_smoothing_s),
            level_filter: Ema::new(cfg.level_smoothing_s),
        })
    }

    /// Samples per channel between estimates.
    pub fn hop_samples(&self) -> usize {
        self.hop
    }

    /// Samples per channel in one analysis frame.
    pub fn frame_samples(&self) -> usize {
        self.n
    }

    /// Feeds interleaved stereo f32 samples (full scale ±1.0; channel 0 =
    /// LEFT). `t_first` is the time of the first frame of `interleaved`.
    /// Calls `on_estimate` once per completed hop. A trailing half frame is
    /// ignored. No allocation, no locks.
    pub fn push_f32(
        &mut self,
        interleaved: &[f32],
        t_first: Time,
        on_estimate: impl FnMut(&Estimate),
    ) {
        self.push_with(interleaved, t_first, |x| *x, on_estimate);
    }

    /// As [`Self::push_f32`] for signed 16-bit samples (ALSA S16_LE).
    pub fn push_i16(
        &mut self,
        interleaved: &[i16],
        t_first: Time,
        on_estimate: impl FnMut(&Estimate),
    ) {
        self.push_with(
            interleaved,
            t_first,
            |x| f32::from(*x) * (1.0 / 32_768.0),
            on_estimate,
        );
    }

    /// As [`Self::push_f32`] for signed 32-bit samples (ALSA S32_LE; 24-bit
    /// codecs deliver their samples in the upper bits).
    pub fn push_i32(
        &mut self,
        interleaved: &[i32],
        t_first: Time,
        on_estimate: impl FnMut(&Estimate),
    ) {
        self.push_with(
            interleaved,
            t_first,
            |x| *x as f32 * (1.0 / 2_147_483_648.0),
            on_estimate,
        );
    }

    /// Forgets all audio and averages, as after construction.
    pub fn reset(&mut self) {
        self.frame_l.fill(0.0);
        self.frame_r.fill(0.0);
        self.staged = 0;
        self.seen = 0;
        self.tainted_until = 0;
        self.corr.fill(0.0);
        self.energy_avg = 0.0;
        self.hops = 0;
        match &mut self.engine {
            Engine::Gcc(g) => g.reset(),
            Engine::Ncc(c) => c.reset(),
        }
        self.bearing_filter.reset();
        self.level_filter.reset();
    }

    #[inline]
    fn push_with<S>(
        &mut self,
        interleaved: &[S],
        t_first: Time,
        to_f32: impl Fn(&S) -> f32,
        mut on_estimate: impl FnMut(&Estimate),
    ) {
        let frames = interleaved.len() / 2;
        let mut i = 0;
        while i < frames {
            let take = (self.hop - self.staged).min(frames - i);
            let src = &interleaved[2 * i..2 * (i + take)];
            let dst_l = &mut self.stage_l[self.staged..self.staged + take];
            let dst_r = &mut self.stage_r[self.staged..self.staged + take];
            let mut bad = false;
            for ((pair, dl), dr) in src.chunks_exact(2).zip(dst_l).zip(dst_r) {
                let (a, b) = (to_f32(&pair[0]), to_f32(&pair[1]));
                // `!(|x| <= MAX)` is also true for NaN.
                let a_ok = a.abs() <= MAX_SAMPLE;
                let b_ok = b.abs() <= MAX_SAMPLE;
                *dl = if a_ok { a } else { 0.0 };
                *dr = if b_ok { b } else { 0.0 };
                bad |= !(a_ok && b_ok);
            }
            self.staged += take;
            self.seen += take as u64;
            i += take;
            if bad {
                // The corrupt samples stay in the frame for `n` more samples.
                self.tainted_until = self.seen + self.n as u64;
            }
            if self.staged == self.hop {
                self.staged = 0;
                self.shift_in_stage();
                if self.seen >= self.n as u64 {
                    // Index in this chunk of the newest sample of the frame.
                    let newest = i as i64 - 1;
                    let est = self.analyse(t_first, newest);
                    on_estimate(&est);
                }
            }
        }
    }

    fn shift_in_stage(&mut self) {
        let (n, h) = (self.n, self.hop);
        self.frame_l.copy_within(h.., 0);
        self.frame_r.copy_within(h.., 0);
        self.frame_l[n - h..].copy_from_slice(&self.stage_l);
        self.frame_r[n - h..].copy_from_slice(&self.stage_r);
    }

    /// Time of the frame centre, `newest` being the chunk index of the
    /// frame's newest sample.
    fn frame_time(&self, t_first: Time, newest: i64) -> Time {
        // Centre = newest − (n − 1)/2 samples; in ns, doubled to stay integral.
        let twice = 2 * i128::from(newest) - (self.n as i128 - 1);
        let offset_ns = twice * 1_000_000_000 / (2 * self.fs as i128);
        let ns = i128::from(t_first.as_nanos()) + offset_ns;
        Time::from_nanos(ns.clamp(0, i128::from(u64::MAX)) as u64)
    }

    fn analyse(&mut self, t_first: Time, newest: i64) -> Estimate {
        let t = self.frame_time(t_first, newest);
        let (e_l, e_r) = (energy(&self.frame_l), energy(&self.frame_r));
        let raw_level = level::mean_level_db(e_l, e_r, self.n);
        let e_now = 0.5 * (e_l + e_r);
        self.energy_avg += self.alpha * (e_now - self.energy_avg);
        self.hops = self.hops.saturating_add(1);
        let fade_db = if self.energy_avg > 0.0 {
            10.0 * (e_now.max(1e-30) / self.energy_avg).log10()
        } else {
            0.0
        };
        let (confidence, coherence, direct_fraction, pk) = match &mut self.engine {
            Engine::Gcc(g) => {
                let a = g.analyse(&self.frame_l, &self.frame_r, &mut self.corr);
                (a.confidence, a.coherence, a.direct_fraction, a.peak)
            }
            Engine::Ncc(c) => {
                c.analyse(&self.frame_l, &self.frame_r, &mut self.corr);
                let pk = peak::find_peak(&self.corr);
                let s = pk.value.clamp(0.0, 1.0);
                (s, s, 1.0, pk)
            }
        };
        let lag = pk.index as f64 - self.max_lag as f64 + pk.offset;
        let itd_s = lag / self.fs;
        let raw_bearing = (lag * self.sin_per_lag).clamp(-1.0, 1.0).asin(); // eq. 5
        let samples_ok = self.seen >= self.tainted_until;
        let threshold = match &self.engine {
            // Onset weighting averages fewer frames: its own count.
            Engine::Gcc(g) => match g.onset_frames() {
                Some(frames) => self.gate.coherence_threshold_for_frames(frames),
                None => self.gate.coherence_threshold(self.hops),
            },
            Engine::Ncc(_) => self.gate.coherence_threshold(self.hops),
        };
        let reason = self.gate.judge(
            samples_ok,
            raw_level,
            fade_db,
            coherence,
            threshold,
            pk.interior,
        );
        let valid = reason.is_none();
        let bearing_rad = if valid {
            self.bearing_filter.update(t, raw_bearing)
        } else {
            raw_bearing
        };
        let level_db = if samples_ok {
            self.level_filter.update(t, raw_level)
        } else {
            raw_level
        };
        let distance_m = match (self.reference, reason) {
            (_, Some(InvalidReason::Silent | InvalidReason::NonFinite)) | (None, _) => None,
            (Some((l_ref, r_ref)), _) => Some(level::distance_m(
                level::direct_level_db(level_db, direct_fraction),
                l_ref,
                r_ref,
            )),
        };
        Estimate {
            t,
            itd_s,
            bearing_rad,
            level_db,
            distance_m,
            confidence,
            coherence,
            direct_fraction,
            valid,
            invalid_reason: reason,
        }
    }
}

impl Estimate {
    /// The level eq. 8 reads: the direct sound's, `level_db` lowered by
    /// the direct fraction (equal to `level_db` when that is 1), dB re full
    /// scale. Calibrate `reference_level_db` with this.
    pub fn direct_level_db(&self) -> f64 {
        level::direct_level_db(self.level_db, self.direct_fraction)
    }
}

/// The correlation engine for `cfg.method`, with what the gate needs to
/// know of its statistics.
struct Built {
    engine: Engine,
    /// Independent values per analysis frame.
    values_per_frame: f64,
    /// Samples between two independent frames.
    frame_spacing: f64,
}

impl Built {
    /// Builds the engine; `Err` says why the band does not fit the rate.
    /// `geometric` is the microphones' spacing in samples of sound travel,
    /// `d_m/v_s·f_s`.
    fn new(
        cfg: &LocalizerConfig,
        fs: f64,
        geometric: f64,
        max_lag: usize,
        alpha: f64,
    ) -> Result<Built, String> {
        let n = cfg.frame_samples as usize;
        let (values_per_frame, frame_spacing);
        let engine = match cfg.method {
            Method::GccPhat => {
                let k_lo = ((cfg.band_low_hz * n as f64 / fs).ceil() as usize).max(1);
                let high = cfg.band_high_hz.min(0.45 * fs);
                let k_hi = (high * n as f64 / fs).floor() as usize;
                if k_hi >= n / 2 || k_hi < k_lo + 2 {
                    return Err(format!(
                        "the band {}–{high} Hz must hold at least 3 FFT bins below 0.45·f_s ({} Hz)",
                        cfg.band_low_hz,
                        0.45 * fs
                    ));
                }
                // Independent bins: the Hann window's noise bandwidth is 1.5;
                // Hann frames half a frame apart are nearly independent.
                values_per_frame = (k_hi + 1 - k_lo) as f64 / 1.5;
                frame_spacing = (n / 2) as f64;
                let g = GccPhat::new(
                    n,
                    k_lo,
                    k_hi,
                    max_lag,
                    alpha as f32,
                    cfg.minimum_phase_equalization,
                    cfg.onset_weighting,
                );
                Engine::Gcc(Box::new(if cfg.direct_sound_distance {
                    g.with_direct_fraction(geometric)
                } else {
                    g
                }))
            }
            Method::Ncc => {
                // Independent samples of the core, for white noise;
                // rectangular frames are independent only when disjoint.
                values_per_frame = (n - 2 * max_lag) as f64;
                frame_spacing = n as f64;
                Engine::Ncc(Box::new(Ncc::new(n, max_lag, alpha)))
            }
        };
        Ok(Built {
            engine,
            values_per_frame,
            frame_spacing,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::acoustics::fractional_delay::delay_signal;
    use crate::acoustics::signal::white_noise;

    /// Interleaves `l` and `r`.
    fn interleave(l: &[f32], r: &[f32]) -> Vec<f32> {
        l.iter().zip(r).flat_map(|(&a, &b)| [a, b]).collect()
    }

    fn run(cfg: &LocalizerConfig, x: &[f32]) -> Vec<Estimate> {
        let mut loc = Localizer::new(cfg, 48_000).unwrap();
        let mut out = Vec::new();
        loc.push_f32(x, Time::ZERO, |e| out.push(*e));
        out
    }

    #[test]
    fn left_lead_gives_positive_itd_and_bearing_for_both_methods() {
        let s = white_noise(1, 48_000, 0.1);
        // Right hears it 10.3 samples later: source on the left.
        let r = delay_signal(&s, 10.3, 32);
        let x = interleave(&s, &r);
        for method in [Method::GccPhat, Method::Ncc] {
            let cfg = LocalizerConfig {
                method,
                ..LocalizerConfig::default()
            };
            let est = run(&cfg, &x);
            assert_eq!(est.len(), (48_000 - 1024) / 512 + 1);
            // Parabolic refinement is biased on the sharp full-band NCC peak.
            let tol = if method == Method::Ncc { 0.15 } else { 0.02 };
            for e in &est[5..] {
                assert!(e.valid, "{method:?} {e:?}");
                assert!((e.itd_s * 48_000.0 - 10.3).abs() < tol, "{method:?} {e:?}");
                assert!(e.bearing_rad > 0.0);
            }
        }
    }

    #[test]
    fn estimate_time_is_the_frame_centre() {
        let cfg = LocalizerConfig::default();
        let mut loc = Localizer::new(&cfg, 48_000).unwrap();
        let x = vec![0.0f32; 2 * 2048];
        let mut times = Vec::new();
        loc.push_f32(&x, Time::from_nanos(1_000_000_000), |e| times.push(e.t));
        // First estimate after 1024 samples: centre at 511.5 samples.
        let want = 1_000_000_000 + (511.5e9 / 48_000.0) as u64;
        assert_eq!(times[0].as_nanos(), want);
        let step = times[1].as_nanos() - times[0].as_nanos();
        assert!((step as f64 - 512e9 / 48_000.0).abs() <= 1.0, "{step}");
    }

    #[test]
    fn config_that_does_not_fit_the_rate_is_refused() {
        let cfg = LocalizerConfig::default();
        assert!(matches!(
            Localizer::new(&cfg, 500),
            Err(LocalizeError::SampleRate { .. })
        ));
        // Low rates work with the default band: its top is lowered.
        assert!(Localizer::new(&cfg, 8_000).is_ok());
        let narrow = LocalizerConfig {
            band_low_hz: 3_700.0,
            ..cfg.clone()
        };
        assert!(matches!(
            Localizer::new(&narrow, 8_000),
            Err(LocalizeError::SampleRate { .. })
        ));
        let small = LocalizerConfig {
            frame_samples: 128,
            hop_samples: 64,
            ..cfg.clone()
        };
        assert!(Localizer::new(&small, 48_000).is_err());
        let bad = LocalizerConfig {
            mic_spacing_m: -1.0,
            ..cfg
        };
        assert!(matches!(
            Localizer::new(&bad, 48_000),
            Err(LocalizeError::Config(_))
        ));
    }
}
