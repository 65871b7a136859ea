//! Microphone synthesis: the two signals the robot's microphones would
//! record, from the sound paths of [`super::paths`] and the speaker's noise.
//!
//! Purpose: feed the REAL localizer with audio that carries every cue it
//! uses — the interaural delay from the exact path lengths, the 1/r level
//! (eq. 8's distance cue), the diffracted and reflected taps — at the
//! configured sample rate, cheaply enough for a closed loop far faster than
//! real time.
//!
//! Model:
//! - The speaker plays unit-RMS Gaussian noise, flat from `source_low_hz`
//!   to `source_high_hz` (a loudspeaker's band; at most 0.7 of Nyquist, where
//!   the delay kernel's gain is flat to 0.01 dB for every fractional delay —
//!   beyond it the gain depends on the fraction, which would make the level,
//!   hence eq. 8's distance, depend on the path length by up to 0.5 dB). The
//!   noise is a seeded loop of `source_loop_s` synthesized in the frequency
//!   domain (random complex amplitudes in the band, one inverse FFT), so it
//!   repeats without a seam (a noise file on repeat; every delay in a room is
//!   far shorter than the loop), optionally gated by on/off bursts. It has
//!   been playing long before the run starts, so the first block already
//!   carries every delayed tap.
//! - Microphone `i` hears `Σ_taps p₁ · g · s(t − ℓ/c)`: `p₁` the speaker's
//!   RMS pressure at 1 m (`20 µPa · 10^(L/20)`), `g` the tap's gain (1/r,
//!   Maekawa's diffraction loss, the wall reflection coefficient), `ℓ` its
//!   path length, `c` the speed of sound.
//! - Pressure becomes digital full scale through the sensitivity: a 94 dB SPL
//!   (1 Pa RMS) sound gives `sensitivity_dbfs` (default −26 dBFS, a typical
//!   MEMS microphone), i.e. RMS `10^(−26/20) = 0.050` per Pa. The speaker's
//!   80 dB at 1 m is then −40 dBFS, at 0.5 m −34 dBFS.
//! - Self-noise: independent white noise per microphone at the equivalent
//!   level `self_noise_db_spl` (30 dB SPL: −90 dBFS).
//! - Reverberation (optional, [`MicParams::tail`]): the diffuse tail of
//!   [`crate::acoustics::diffuse`], fed with the speaker's signal as it is
//!   emitted and scaled like a tap of gain 1, added to both microphones as
//!   heard where they are in the room.
//!
//! Algorithm: the delays `ℓ/c·f_s` are fractional; each tap is read from the
//! source history with the acoustics module's Kaiser-windowed sinc kernel
//! ([`SincTable`], `2·kernel_half` taps). The taps are held constant over a
//! block (one plant step, 1 ms) and the block crossfades linearly from the
//! previous block's tap set to the new one, i.e. the impulse response is
//! interpolated linearly in time: no clicks when the robot moves, a path
//! appears or the diffraction corner changes. Per tap and block the kernel
//! is looked up once; the inner loop is a short FIR over contiguous
//! samples (the history is a mirrored ring), up to 16 outputs at a time
//! summed in registers, which the compiler vectorizes.
//! Self-noise is read from two seeded noise loops at a random offset per
//! block, so it costs a copy, not a Gaussian draw per sample.
//!
//! Invariants: deterministic for a seed; nothing allocates after
//! [`MicSynth::new`]; delays beyond `max_path_m` are clamped (and counted);
//! every output sample is finite.

use super::paths::TapList;
use super::rng::{Stream, stream};
use super::{SimError, check_range};
use crate::acoustics::diffuse::{DiffuseTail, TailParams};
use crate::acoustics::fractional_delay::SincTable;
use crate::acoustics::signal::{Bursts, WhiteNoise};

/// Most frames one [`MicSynth::render`] call produces.
pub(crate) const MAX_BLOCK_FRAMES: usize = 2048;

/// Self-noise loop length per microphone, samples.
const NOISE_LOOP: usize = 1 << 16;

/// Pressure of 0 dB SPL, Pa.
const P_REF_PA: f64 = 20e-6;

/// On/off bursts of the speaker's noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BurstSpec {
    /// Sound on, s.
    pub on_s: f64,
    /// Silence, s.
    pub off_s: f64,
    /// Raised-cosine ramp inside each burst, s.
    pub ramp_s: f64,
}

/// Parameters of the microphone synthesis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MicParams {
    /// Sample rate, Hz (`[audio] rate_hz`).
    pub sample_rate_hz: u32,
    /// Speed of sound, m/s (the scenario's).
    pub speed_of_sound_mps: f64,
    /// Level of a 94 dB SPL sound in the recording, dBFS (RMS 1.0 = 0 dBFS).
    pub sensitivity_dbfs: f64,
    /// Add microphone self-noise.
    pub self_noise: bool,
    /// Its equivalent level, dB SPL.
    pub self_noise_db_spl: f64,
    /// Half-length of the fractional-delay kernel, taps per side.
    pub kernel_half: usize,
    /// Length of the speaker's noise loop, s.
    pub source_loop_s: f64,
    /// Lower edge of the speaker's band, Hz.
    pub source_low_hz: f64,
    /// Upper edge of the speaker's band, Hz (clamped to 0.7 of Nyquist).
    pub source_high_hz: f64,
    /// Optional on/off bursts.
    pub bursts: Option<BurstSpec>,
    /// Longest path a tap may have; longer ones are clamped, m.
    pub max_path_m: f64,
    /// The room's diffuse tail, if reverberant (its sample rate is
    /// `sample_rate_hz`).
    pub tail: Option<TailParams>,
}

impl Default for MicParams {
    fn default() -> Self {
        MicParams {
            sample_rate_hz: 48_000,
            speed_of_sound_mps: 343.0,
            sensitivity_dbfs: -26.0,
            self_noise: true,
            self_noise_db_spl: 30.0,
            kernel_half: 8,
            source_loop_s: 4.0,
            source_low_hz: 50.0,
            source_high_hz: 16_000.0,
            bursts: None,
            max_path_m: 40.0,
            tail: None,
        }
    }
}

impl MicParams {
    /// Full-scale RMS per pascal RMS: `10^((sensitivity − 0 dB re 1 Pa)/20)`.
    pub(crate) fn fs_per_pa(&self) -> f64 {
        10f64.powf(self.sensitivity_dbfs / 20.0)
    }

    /// The recorded level, dBFS, of a sound of `spl_db` dB SPL.
    pub(crate) fn dbfs_of_spl(&self, spl_db: f64) -> f64 {
        spl_db - 94.0 + self.sensitivity_dbfs
    }

    fn validate(&self) -> Result<(), SimError> {
        check_range(
            "mics.sample_rate_hz",
            f64::from(self.sample_rate_hz),
            8_000.0,
            384_000.0,
        )?;
        check_range(
            "mics.speed_of_sound_mps",
            self.speed_of_sound_mps,
            100.0,
            2000.0,
        )?;
        check_range("mics.sensitivity_dbfs", self.sensitivity_dbfs, -120.0, 0.0)?;
        check_range(
            "mics.self_noise_db_spl",
            self.self_noise_db_spl,
            -50.0,
            140.0,
        )?;
        check_range("mics.kernel_half", self.kernel_half as f64, 2.0, 64.0)?;
        check_range("mics.source_loop_s", self.source_loop_s, 0.1, 60.0)?;
        check_range("mics.source_low_hz", self.source_low_hz, 0.0, 100_000.0)?;
        check_range(
            "mics.source_high_hz",
            self.source_high_hz,
            self.source_low_hz + 1.0,
            1_000_000.0,
        )?;
        check_range("mics.max_path_m", self.max_path_m, 0.1, 1000.0)?;
        if let Some(b) = self.bursts {
            check_range("mics.bursts.on_s", b.on_s, 1e-3, 60.0)?;
            check_range("mics.bursts.off_s", b.off_s, 0.0, 60.0)?;
            check_range("mics.bursts.ramp_s", b.ramp_s, 0.0, 1.0)?;
        }
        Ok(())
    }
}

/// The two-microphone synthesizer. See the module documentation.
#[derive(Debug, Clone)]
pub struct MicSynth {
    kernel: SincTable,
    half: usize,
    samples_per_m: f64,
    max_delay: f64,
    /// Full-scale amplitude of a tap of gain 1.
    amp_per_gain: f64,
    noise_amp: f32,
    self_noise: bool,
    // The speaker's signal.
    source: Vec<f32>,
    source_pos: usize,
    bursts: Option<Bursts>,
    /// Mirrored ring of the source: sample `k` at `k & mask` and `+ cap`.
    hist: Vec<f32>,
    cap: usize,
    mask: usize,
    /// Source samples written so far.
    written: u64,
    /// Source index heard at zero delay by output frame 0.
    offset: u64,
    // Self-noise.
    noise: [Vec<f32>; 2],
    rng: Stream,
    // Per-block state.
    prev: [TapList; 2],
    have_prev: bool,
    frame: u64,
    coef: Vec<f32>,
    acc: Vec<f32>,
    tmp: Vec<f32>,
    ramp: Vec<f32>,
    clamped: u64,
    /// The diffuse tail (fed at the level of a tap of gain 1) and its
    /// per-block outputs.
    tail: Option<Box<DiffuseTail>>,
    tail_out: [Vec<f32>; 2],
}

impl MicSynth {
    /// A synthesizer for a speaker of `level_db` dB SPL at 1 m, seeded with
    /// `seed`. Allocates every buffer.
    pub fn new(params: MicParams, level_db: f64, seed: u64) -> Result<MicSynth, SimError> {
        params.validate()?;
        check_range("speaker.level_db", level_db, 0.0, 140.0)?;
        let fs = f64::from(params.sample_rate_hz);
        let kernel = SincTable::new(params.kernel_half);
        let half = kernel.half();
        let samples_per_m = fs / params.speed_of_sound_mps;
        let max_delay = params.max_path_m * samples_per_m;
        let need = MAX_BLOCK_FRAMES + max_delay.ceil() as usize + 2 * half + 4;
        let cap = need.next_power_of_two();
        let loop_len = (params.source_loop_s * fs).round().max(1.0) as usize;
        let high = params.source_high_hz.min(0.35 * fs);
        let source = band_noise(seed, loop_len, params.source_low_hz / fs, high / fs)?;
        let mut noise = [vec![0.0f32; NOISE_LOOP], vec![0.0f32; NOISE_LOOP]];
        WhiteNoise::with_stream(seed, stream::MIC_NOISE_LEFT, 1.0).fill(&mut noise[0]);
        WhiteNoise::with_stream(seed, stream::MIC_NOISE_RIGHT, 1.0).fill(&mut noise[1]);
        let fs_per_pa = params.fs_per_pa();
        let bursts = params
            .bursts
            .map(|b| Bursts::new(b.on_s, b.off_s, b.ramp_s, fs, 0.0));
        let amp_per_gain = P_REF_PA * 10f64.powf(level_db / 20.0) * fs_per_pa;
        let tail = match params.tail {
            Some(t) => Some(Box::new(
                DiffuseTail::new(TailParams {
                    sample_rate_hz: fs,
                    ..t
                })
                .map_err(|e| SimError::Parameter {
                    name: "acoustics.rt60_s",
                    message: e.to_string(),
                })?
                // The source at the level of a tap of gain 1.
                .with_input_gain(amp_per_gain as f32),
            )),
            None => None,
        };
        let tail_len = if tail.is_some() { MAX_BLOCK_FRAMES } else { 0 };
        Ok(MicSynth {
            kernel,
            half,
            samples_per_m,
            max_delay,
            amp_per_gain,
            noise_amp: (P_REF_PA * 10f64.powf(params.self_noise_db_spl / 20.0) * fs_per_pa) as f32,
            self_noise: params.self_noise,
            source,
            source_pos: 0,
            bursts,
            hist: vec![0.0; 2 * cap],
            cap,
            mask: cap - 1,
            written: 0,
            offset: max_delay.ceil() as u64 + 2 * half as u64 + 1,
            noise,
            rng: Stream::new(seed, stream::MIC_NOISE_OFFSETS),
            prev: [TapList::new(), TapList::new()],
            have_prev: false,
            frame: 0,
            coef: vec![0.0; 2 * half],
            acc: vec![0.0; MAX_BLOCK_FRAMES],
            tmp: vec![0.0; MAX_BLOCK_FRAMES],
            ramp: vec![0.0; MAX_BLOCK_FRAMES],
            clamped: 0,
            tail,
            tail_out: [vec![0.0; tail_len], vec![0.0; tail_len]],
        })
    }

    #[cfg(test)]
    /// How many tap delays were beyond `max_path_m` and clamped.
    pub(crate) fn clamped_delays(&self) -> u64 {
        self.clamped
    }

    /// The full-scale RMS a tap of gain `g` produces.
    pub fn tap_rms(&self, gain: f64) -> f64 {
        self.amp_per_gain * gain
    }

    /// Renders the next `frames` frames, interleaved (channel 0 = LEFT) into
    /// `out[..2·frames]`, crossfading from the previous call's taps to
    /// `taps` (the first call uses `taps` throughout). `taps[0]` is the left
    /// microphone's; `mics_m` are the microphones' positions (room frame,
    /// m, left first), where the diffuse tail is heard. No allocation.
    pub fn render(
        &mut self,
        taps: &[TapList; 2],
        mics_m: [[f64; 2]; 2],
        frames: usize,
        out: &mut [f32],
    ) -> Result<(), SimError> {
        if frames > MAX_BLOCK_FRAMES || out.len() < 2 * frames {
            return Err(SimError::BufferLength {
                got: out.len(),
                expected: 2 * frames.min(MAX_BLOCK_FRAMES),
            });
        }
        if frames == 0 {
            return Ok(());
        }
        if !self.have_prev {
            self.prev = *taps;
            self.have_prev = true;
        }
        // The newest source sample any tap reads is
        // frame + frames − 1 + offset + half − 1 (zero delay).
        let newest = self.frame + frames as u64 + self.offset + self.half as u64;
        self.write_source_to(newest);
        for (i, r) in self.ramp[..frames].iter_mut().enumerate() {
            *r = (i + 1) as f32 / frames as f32;
        }
        if let Some(tail) = &mut self.tail {
            // The source as emitted for these frames (zero delay): a
            // contiguous run of the mirrored ring.
            let first = (self.frame + self.offset) as usize & self.mask;
            let [l, r] = &mut self.tail_out;
            l[..frames].fill(0.0);
            r[..frames].fill(0.0);
            tail.process(
                &self.hist[first..first + frames],
                mics_m,
                &mut l[..frames],
                &mut r[..frames],
            );
        }
        for ch in 0..2 {
            self.acc[..frames].fill(0.0);
            if self.tail.is_some() {
                self.acc[..frames].copy_from_slice(&self.tail_out[ch][..frames]);
            }
            let prev = self.prev[ch];
            if prev == taps[ch] {
                for t in taps[ch].as_slice() {
                    self.add_tap(t.length_m, t.gain, frames, Fade::Hold);
                }
            } else {
                for t in prev.as_slice() {
                    self.add_tap(t.length_m, t.gain, frames, Fade::Out);
                }
                for t in taps[ch].as_slice() {
                    self.add_tap(t.length_m, t.gain, frames, Fade::In);
                }
            }
            if self.self_noise {
                let len = self.noise[ch].len();
                let start =
                    ((self.rng.uniform() * (len - frames) as f64) as usize).min(len - frames);
                let a = self.noise_amp;
                for (x, &n) in self.acc[..frames]
                    .iter_mut()
                    .zip(&self.noise[ch][start..start + frames])
                {
                    *x += a * n;
                }
            }
            for (o, &x) in out[ch..2 * frames].iter_mut().step_by(2).zip(&self.acc) {
                *o = x;
            }
        }
        self.prev = *taps;
        self.frame += frames as u64;
        Ok(())
    }

    /// Writes source samples up to index `end` (exclusive).
    fn write_source_to(&mut self, end: u64) {
        while self.written < end {
            let mut v = self.source[self.source_pos];
            self.source_pos += 1;
            if self.source_pos == self.source.len() {
                self.source_pos = 0;
            }
            if let Some(b) = &mut self.bursts {
                v *= b.next_gain();
            }
            let p = (self.written as usize) & self.mask;
            self.hist[p] = v;
            self.hist[p + self.cap] = v;
            self.written += 1;
        }
    }

    /// Adds one tap, faded as asked, to `acc[..frames]`.
    fn add_tap(&mut self, length_m: f64, gain: f64, frames: usize, fade: Fade) {
        let amp = (self.amp_per_gain * gain) as f32;
        if amp == 0.0 || !amp.is_finite() || !length_m.is_finite() {
            return;
        }
        let mut d = length_m * self.samples_per_m;
        if d > self.max_delay {
            self.clamped += 1;
            d = self.max_delay;
        }
        let d = d.max(0.0);
        let whole = d.floor();
        self.kernel.taps(d - whole, &mut self.coef);
        // Source index weighed by coefficient 0 at the block's first frame.
        let s0 = self.frame + self.offset + self.half as u64 - 1 - whole as u64;
        // Coefficient t weighs source sample s0 − t: one contiguous window
        // of the mirrored ring holds them all, oldest first.
        let taps = self.coef.len();
        let first = ((s0 - (taps as u64 - 1)) as usize) & self.mask;
        let window = &self.hist[first..first + taps - 1 + frames];
        fir(window, &self.coef, &mut self.tmp[..frames]);
        let tmp = &self.tmp[..frames];
        let acc = &mut self.acc[..frames];
        match fade {
            Fade::Hold => {
                for (a, &y) in acc.iter_mut().zip(tmp.iter()) {
                    *a += amp * y;
                }
            }
            Fade::In => {
                for ((a, &y), &w) in acc.iter_mut().zip(tmp.iter()).zip(&self.ramp) {
                    *a += amp * w * y;
                }
            }
            Fade::Out => {
                for ((a, &y), &w) in acc.iter_mut().zip(tmp.iter()).zip(&self.ramp) {
                    *a += amp * (1.0 - w) * y;
                }
            }
        }
    }
}

/// `out[j] = Σₜ coef[t]·window[T − 1 − t + j]` (`T` coefficients; `window`
/// at least `T − 1 + out.len()` long, else it panics), the terms added in
/// the order of `t` from 0.0, so bit for bit what one pass per coefficient
/// over `out` gives. The outputs are summed in registers, 16 at a time,
/// then 8 and one, instead of `out` being loaded and stored once per
/// coefficient (the add's latency, not the loads, bounds a narrower run; 32
/// at a time was slower). One window, sliced once per run, keeps the
/// bounds checks out of the inner loop.
fn fir(window: &[f32], coef: &[f32], out: &mut [f32]) {
    let mut j = 0;
    j = fir_runs::<16>(window, coef, out, j);
    j = fir_runs::<8>(window, coef, out, j);
    fir_runs::<1>(window, coef, out, j);
}

/// [`fir`]'s outputs from `j` on, `N` at a time while `N` remain; returns
/// the first output not written.
#[inline(always)]
fn fir_runs<const N: usize>(window: &[f32], coef: &[f32], out: &mut [f32], mut j: usize) -> usize {
    let last = coef.len().saturating_sub(1);
    while out.len() - j >= N {
        let x = &window[j..j + last + N];
        let mut y = [0f32; N];
        for (t, &h) in coef.iter().enumerate() {
            for (a, &v) in y.iter_mut().zip(&x[last - t..][..N]) {
                *a += h * v;
            }
        }
        out[j..j + N].copy_from_slice(&y);
        j += N;
    }
    j
}

/// `n` samples of unit-RMS Gaussian noise, flat between the normalized
/// frequencies `lo` and `hi` (cycles per sample), periodic in `n`.
fn band_noise(seed: u64, n: usize, lo: f64, hi: f64) -> Result<Vec<f32>, SimError> {
    use realfft::num_complex::Complex;
    let c2r = realfft::RealFftPlanner::<f64>::new().plan_fft_inverse(n);
    let mut spec = c2r.make_input_vec();
    let mut draw = WhiteNoise::with_stream(seed, stream::MIC_SOURCE, 1.0);
    let bins = spec.len();
    let (k_lo, k_hi) = (
        ((lo * n as f64).ceil() as usize).max(1),
        ((hi * n as f64).floor() as usize).min(bins - 2),
    );
    for (k, c) in spec.iter_mut().enumerate() {
        *c = if (k_lo..=k_hi).contains(&k) {
            Complex::new(draw.next_standard(), draw.next_standard())
        } else {
            Complex::new(0.0, 0.0)
        };
    }
    let mut x = c2r.make_output_vec();
    c2r.process(&mut spec, &mut x)
        .map_err(|e| SimError::Parameter {
            name: "mics.source",
            message: format!("inverse FFT failed: {e}"),
        })?;
    let rms = (x.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    if !(rms.is_finite() && rms > 0.0) {
        return Err(SimError::Parameter {
            name: "mics.source_high_hz",
            message: "the band holds no frequency of the loop".into(),
        });
    }
    Ok(x.iter().map(|v| (v / rms) as f32).collect())
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fade {
    Hold,
    In,
    Out,
}

#[cfg(test)]
mod tests;
