//! The late reverberant tail of a room as two microphones hear it: a
//! feedback delay network whose outputs arrive as plane waves from all
//! directions, so the tail has a room's decay, energy and the interaural
//! coherence of a diffuse field.
//!
//! Purpose: the closed-loop simulator renders the direct sound, diffraction
//! and the early image sources tap by tap; beyond the image order it renders,
//! a room's sound is a diffuse field. This module adds that field, cheaply
//! enough to keep the simulator far faster than real time.
//!
//! Algorithm:
//! - **Energy (statistical room acoustics).** For a room of volume `V`,
//!   surface `S` and mean energy absorption `ᾱ`, the reverberant energy of
//!   a source relative to its direct sound at 1 m is `16π·(1 − ᾱ)/(S·ᾱ)`
//!   (the `4/R` term of the room equation, `R = S·ᾱ/(1 − ᾱ)`, over the
//!   direct term `1/(4π·r²)`). After `K` reflections a ray keeps
//!   `(1 − ᾱ)^K` of its energy, so the part beyond image order `K` is
//!   `16π·(1 − ᾱ)^(K+1)/(S·ᾱ)` ([`late_energy`]). It starts after `K + 1`
//!   mean free paths, `(K + 1)·4V/(S·c)`.
//! - **Decay.** `N = 16` delay lines of mutually prime lengths, spread
//!   geometrically over 11–37 ms (±3 % by the seed), feed back through the normalised 16-point
//!   Hadamard matrix (lossless and dense, so the echo density builds up
//!   fast). Line `i` is attenuated by `g_i = 10^(−3·m_i/(f_s·T60))`: every
//!   path through the network loses 60 dB per `T60`, whatever its lines.
//!   The source enters every line, with a seeded sign and a distinct input
//!   delay per line (0–4.7 ms), so the lines start decorrelated.
//! - **Coherence and motion.** Each line is heard as 4 plane waves, 31 ms
//!   apart, 64 in all, from directions fixed in the room: a spherical
//!   Fibonacci set (wave `m` at height `z_m = −1 + (2m + 1)/64`, azimuth
//!   `φ₀ + m·π(3 − √5)`, `φ₀` seeded), dealt to the lines in a seeded
//!   order. A microphone at `p` (room frame, from [`TailParams::origin_m`])
//!   hears wave `w` at its delay at the origin minus `w·p/c`, rounded to
//!   whole samples: the plane-wave picture of a room's late field, so the
//!   pair's interaural delays follow the robot's heading and the waves'
//!   relative phases its position. A real room's late response changes
//!   completely once a microphone moves by half a wavelength or the pair
//!   turns; a tail fixed to the robot would not change at all, and its
//!   one set of spurious cross-correlation peaks would stay at the same
//!   lags for the whole run. A delay that changes between two
//!   [`DiffuseTail::process`] calls crossfades linearly over the call.
//!   In a 3-D diffuse field the cosine `u` of a direction with the
//!   microphone axis is uniform on [−1, 1] and the coherence of two points
//!   `d` apart is `E[cos(k·d·u)] = sinc(k·d)`; the waves are uncorrelated
//!   with equal energy and the set's projections on any horizontal axis
//!   are close to uniform, so the pair's coherence is a quadrature of that
//!   integral, in expectation over seeds (measured over 8 seeds, third
//!   octaves from 315 Hz to 8 kHz, at several headings: within 0.06 on
//!   average). One realization fluctuates about it, as one source and one
//!   microphone pair in a real room do: by about `1/√(B·T60/2.2)` in a band
//!   of `B` Hz holding that many modes (0.15 in a third octave at 500 Hz
//!   for `T60` = 0.6 s), and by up to 0.2 at high frequencies, where 64
//!   directions at whole-sample delays are a quadrature of the integral.
//!   Below the room's Schroeder frequency
//!   (`2000·√(T60/V)` Hz, about 160 Hz in a 90 m³ room at 0.6 s) neither
//!   a room nor this network is diffuse.
//! - **Level.** [`DiffuseTail::new`] measures the network's impulse response
//!   energy once and scales the outputs so that a unit-RMS white input gives
//!   `energy` (pressure², relative to the direct sound of gain 1) at each
//!   microphone.
//! - **Blocks.** Every line is at least 11 ms long, so a block of up to that
//!   many samples reads only line outputs written before it: the network runs
//!   block by block, each Hadamard stage a vector operation over the block.
//!
//! Not modelled: frequency-dependent absorption (the tail decays equally at
//! every frequency), the room's modes, and the change of the late field's
//! directions over metres (64 plane waves stand for the many image sources
//! beyond the rendered order; their directions are fixed). The line lengths
//! and input delays are fixed design constants of the network, not fitted
//! to any room or benchmark.
//!
//! Invariants: deterministic; nothing allocates after [`DiffuseTail::new`];
//! every output sample is finite for finite input; a microphone farther
//! than [`TailParams::reach_m`] from the origin is heard as at that
//! distance, and a non-finite position keeps the previous delays.

use super::AcousticsError;

/// Delay lines of the network.
const LINES: usize = 16;
/// Shortest and longest line, s.
const LINE_MIN_S: f64 = 0.011;
const LINE_MAX_S: f64 = 0.037;
/// Spacing of the lines' input delays, s (line `i`: `i·INPUT_STEP_S`).
const INPUT_STEP_S: f64 = 0.000_31;
/// Plane waves each line is heard as, at different extra delays.
const WAVES_PER_LINE: usize = 4;
/// Plane waves in all.
const WAVES: usize = LINES * WAVES_PER_LINE;
/// Extra delay between the waves of one line, s (wave `j`: `j·WAVE_STEP_S`).
const WAVE_STEP_S: f64 = 0.031;
/// Longest block the network processes at once, samples.
const SUB_BLOCK: usize = 256;
/// Added before truncating a delay offset to round it (larger than any
/// offset within the reach: 100 m at 384 kHz and 100 m/s is 384 000).
const ROUND_BIAS: f64 = 16_777_216.0;
/// The farthest a microphone may be from the tail's origin, m.
pub(crate) const MAX_REACH_M: f64 = 100.0;

/// The tail's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TailParams {
    /// Sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Reverberation time (60 dB decay), s.
    pub rt60_s: f64,
    /// Distance between the two microphones, m (the level is calibrated for
    /// a pair this far apart at the origin).
    pub mic_spacing_m: f64,
    /// Speed of sound, m/s.
    pub speed_of_sound_mps: f64,
    /// Delay from the source's emission to the tail's start, s.
    pub pre_delay_s: f64,
    /// Tail energy per microphone for a unit-RMS white input (pressure²
    /// relative to a path of gain 1).
    pub energy: f64,
    /// Which line carries which direction, and the input signs: one room
    /// realization per seed.
    pub seed: u64,
    /// Where the plane waves are phased, room frame, m: a microphone there
    /// hears the tail start `pre_delay_s` after the emission, or
    /// `reach_m/c` after it where that is later (no wave arrives before its
    /// travel across the reach).
    pub origin_m: [f64; 2],
    /// The farthest a microphone may be from `origin_m`, m (the tail's
    /// delay lines hold the waves' travel across this reach).
    pub reach_m: f64,
}

impl TailParams {
    /// A pair of microphones `mic_spacing_m` apart at the origin, on the
    /// room's y axis (left first).
    pub(crate) fn mics_at_origin(&self) -> [[f64; 2]; 2] {
        let [x, y] = self.origin_m;
        let h = self.mic_spacing_m / 2.0;
        [[x, y + h], [x, y - h]]
    }
}

/// The late tail's energy and start beyond image order `order`, for a room
/// of `volume_m3` and `surface_m2` with mean absorption `alpha`:
/// `(16π·(1 − ᾱ)^(order+1)/(S·ᾱ), (order + 1)·4V/(S·c))`.
pub(crate) fn late_energy(
    volume_m3: f64,
    surface_m2: f64,
    alpha: f64,
    order: usize,
    speed_of_sound_mps: f64,
) -> (f64, f64) {
    let keep = (1.0 - alpha).powi(order as i32 + 1);
    let energy = 16.0 * std::f64::consts::PI * keep / (surface_m2 * alpha);
    let start_s = (order + 1) as f64 * 4.0 * volume_m3 / (surface_m2 * speed_of_sound_mps);
    (energy, start_s)
}

/// The network. See the module documentation.
#[derive(Debug, Clone)]
pub(crate) struct DiffuseTail {
    /// Line lengths, samples.
    len: [usize; LINES],
    /// Per-line attenuation.
    gain: [f32; LINES],
    /// Per-line input sign.
    sign: [f32; LINES],
    /// Per-line input delay, samples (beyond the pre-delay).
    input_delay: [usize; LINES],
    /// Per plane wave (wave `k` is heard from line `k % LINES`): its delay
    /// at the origin, samples.
    wave_base: [isize; WAVES],
    /// Per plane wave: its direction's horizontal components, in samples of
    /// delay per metre (`w·f_s/c`).
    wave_dir: [[f64; 2]; WAVES],
    /// Per plane wave: the delays to the left and the right microphone in
    /// the last call, and in this one, samples.
    delay: [[usize; 2]; WAVES],
    next: [[usize; 2]; WAVES],
    /// Whether `delay` holds a call's delays yet.
    placed: bool,
    /// Where the waves are phased, m, and the reach around it, m.
    origin: [f64; 2],
    reach_m: f64,
    /// Output scale.
    scale: f32,
    /// Gain applied to every input sample (1 unless set).
    input_gain: f32,
    /// Lines' input histories, mirrored rings of `cap` (sample `k` at
    /// `k & mask` and `+ cap`).
    ring: Vec<f32>,
    cap: usize,
    mask: usize,
    /// Input history, mirrored ring of `in_cap`.
    input: Vec<f32>,
    in_cap: usize,
    in_mask: usize,
    /// Samples processed.
    n: u64,
    /// Pre-delay, samples.
    pre: usize,
    /// Scratch: one sub-block per line.
    work: Vec<f32>,
    /// Scratch: a sub-block's crossfade weights.
    fade: Vec<f32>,
    /// Scratch: where each wave reads its line, for one microphone.
    waves: [Wave; WAVES],
    /// Sample rate, Hz.
    fs: f64,
}

impl DiffuseTail {
    /// A tail for `p`. Allocates every buffer and measures the network's
    /// energy (one impulse response, `1.5·T60` long).
    pub(crate) fn new(p: TailParams) -> Result<DiffuseTail, AcousticsError> {
        let bad = |m: String| Err(AcousticsError::InvalidParams(m));
        if !(p.sample_rate_hz.is_finite() && (8_000.0..=384_000.0).contains(&p.sample_rate_hz)) {
            return bad(format!("tail sample rate {} Hz", p.sample_rate_hz));
        }
        if !(p.rt60_s.is_finite() && p.rt60_s > 0.0 && p.rt60_s <= 20.0) {
            return bad(format!("rt60_s must be in (0, 20] s, got {}", p.rt60_s));
        }
        if !(p.mic_spacing_m.is_finite() && (0.0..=10.0).contains(&p.mic_spacing_m)) {
            return bad(format!("mic spacing {} m", p.mic_spacing_m));
        }
        if !(p.speed_of_sound_mps.is_finite() && (100.0..=2000.0).contains(&p.speed_of_sound_mps)) {
            return bad(format!("speed of sound {} m/s", p.speed_of_sound_mps));
        }
        if !(p.pre_delay_s.is_finite() && (0.0..=1.0).contains(&p.pre_delay_s)) {
            return bad(format!("tail pre-delay {} s", p.pre_delay_s));
        }
        if !(p.energy.is_finite() && p.energy >= 0.0 && p.energy <= 1e6) {
            return bad(format!("tail energy {}", p.energy));
        }
        if !p.origin_m.iter().all(|v| v.is_finite()) {
            return bad(format!("tail origin {:?} m", p.origin_m));
        }
        if !(p.reach_m.is_finite() && (0.0..=MAX_REACH_M).contains(&p.reach_m)) {
            return bad(format!(
                "tail reach {} m (the room must fit within {MAX_REACH_M} m of its centre)",
                p.reach_m
            ));
        }
        let fs = p.sample_rate_hz;
        let mut len = [0usize; LINES];
        let mut rng = p.seed ^ 0x9E37_79B9_7F4A_7C15;
        for i in 0..LINES {
            // Geometric spacing, each length jittered by up to ±3 % with the
            // seed (a room realization), the shortest kept at LINE_MIN_S.
            let jitter = 1.0 + 0.03 * (2.0 * unit(&mut rng) - 1.0);
            let x = (i as f64 / (LINES - 1) as f64 * jitter).clamp(0.0, 1.0);
            let t = LINE_MIN_S * (LINE_MAX_S / LINE_MIN_S).powf(x);
            let mut m = (t * fs).round() as usize;
            while !is_prime(m) || len[..i].contains(&m) {
                m += 1;
            }
            len[i] = m;
        }
        let mut gain = [0f32; LINES];
        for (g, &m) in gain.iter_mut().zip(&len) {
            *g = 10f64.powf(-3.0 * m as f64 / (fs * p.rt60_s)) as f32;
        }
        let per_m = fs / p.speed_of_sound_mps;
        let reach = (p.reach_m * per_m).ceil() as usize;
        let step = (WAVE_STEP_S * fs).round() as usize;
        // Directions: a spherical Fibonacci set, turned by a seeded azimuth,
        // dealt in a seeded order.
        let phi0 = 2.0 * std::f64::consts::PI * unit(&mut rng);
        let mut dirs: [usize; WAVES] = std::array::from_fn(|k| k);
        for k in (1..WAVES).rev() {
            let j = (splitmix(&mut rng) % (k as u64 + 1)) as usize;
            dirs.swap(k, j);
        }
        let mut sign = [1.0f32; LINES];
        for s in sign.iter_mut() {
            if splitmix(&mut rng) & 1 == 1 {
                *s = -1.0;
            }
        }
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        let wave_base: [isize; WAVES] =
            std::array::from_fn(|k| (reach + (k / LINES) * step) as isize);
        let wave_dir: [[f64; 2]; WAVES] = std::array::from_fn(|k| {
            let m = dirs[k] as f64;
            let z = -1.0 + (2.0 * m + 1.0) / WAVES as f64;
            let rho = (1.0 - z * z).max(0.0).sqrt();
            let phi = phi0 + m * golden;
            [rho * phi.cos() * per_m, rho * phi.sin() * per_m]
        });
        let max_wave_delay = wave_base.iter().max().map_or(0, |&b| b as usize + reach);
        let mut input_delay = [0usize; LINES];
        for (i, d) in input_delay.iter_mut().enumerate() {
            *d = (i as f64 * INPUT_STEP_S * fs).round() as usize;
        }
        let pre = ((p.pre_delay_s * fs).round() as usize).saturating_sub(reach);
        let longest = len.iter().copied().max().unwrap_or(1);
        let cap = (longest.max(max_wave_delay) + SUB_BLOCK + 1).next_power_of_two();
        let in_span = pre + input_delay[LINES - 1] + SUB_BLOCK + 1;
        let in_cap = in_span.next_power_of_two();
        let mut tail = DiffuseTail {
            len,
            gain,
            input_delay,
            wave_base,
            wave_dir,
            delay: [[0; 2]; WAVES],
            next: [[0; 2]; WAVES],
            placed: false,
            origin: p.origin_m,
            reach_m: p.reach_m,
            sign,
            scale: 1.0,
            input_gain: 1.0,
            ring: vec![0.0; LINES * 2 * cap],
            cap,
            mask: cap - 1,
            input: vec![0.0; 2 * in_cap],
            in_cap,
            in_mask: in_cap - 1,
            n: 0,
            pre,
            work: vec![0.0; LINES * SUB_BLOCK],
            fade: vec![0.0; SUB_BLOCK],
            waves: [Wave::default(); WAVES],
            fs,
        };
        let e = tail.impulse_energy(p.rt60_s, p.mics_at_origin());
        tail.scale = if e > 0.0 {
            (p.energy / e).sqrt() as f32
        } else {
            0.0
        };
        Ok(tail)
    }

    /// Mean energy of the two outputs' impulse responses at scale 1, over
    /// `1.5·T60` (90 dB of decay), heard by `mics`. Leaves the state
    /// cleared.
    fn impulse_energy(&mut self, rt60_s: f64, mics: [[f64; 2]; 2]) -> f64 {
        let total = (1.5 * rt60_s * self.fs).ceil() as usize + self.pre + SUB_BLOCK;
        let mut x = vec![0.0f32; SUB_BLOCK];
        let (mut l, mut r) = (vec![0.0f32; SUB_BLOCK], vec![0.0f32; SUB_BLOCK]);
        let mut energy = 0.0f64;
        let mut done = 0;
        x[0] = 1.0;
        while done < total {
            l.fill(0.0);
            r.fill(0.0);
            self.process(&x, mics, &mut l, &mut r);
            x[0] = 0.0;
            energy += l
                .iter()
                .chain(&r)
                .map(|&v| f64::from(v) * f64::from(v))
                .sum::<f64>();
            done += SUB_BLOCK;
        }
        self.ring.fill(0.0);
        self.input.fill(0.0);
        self.n = 0;
        self.placed = false;
        energy / 2.0
    }

    /// The tail with every input sample multiplied by `gain` (its energy
    /// scales by `gain²`): a caller whose source is at another level passes
    /// it unscaled.
    pub(crate) fn with_input_gain(mut self, gain: f32) -> DiffuseTail {
        self.input_gain = gain;
        self
    }

    /// Adds the tail of the next `input.len()` source samples to `left` and
    /// `right` (each at least as long), heard by microphones at `mics_m`
    /// (left first, room frame, m; held over the call, crossfaded from the
    /// last call's). No allocation.
    pub(crate) fn process(
        &mut self,
        input: &[f32],
        mics_m: [[f64; 2]; 2],
        left: &mut [f32],
        right: &mut [f32],
    ) {
        self.place(mics_m);
        let mut start = 0;
        // No block longer than the shortest line: its outputs must all have
        // been written before the block.
        let block = SUB_BLOCK.min(self.len[0]);
        while start < input.len() {
            let end = (start + block).min(input.len());
            self.sub_block(
                &input[start..end],
                &mut left[start..end],
                &mut right[start..end],
                (start, input.len()),
            );
            start = end;
        }
        self.delay = self.next;
    }

    /// The waves' delays to microphones at `mics_m` into `next` (the first
    /// call's into `delay` too).
    fn place(&mut self, mics_m: [[f64; 2]; 2]) {
        for (m, p) in mics_m.iter().enumerate() {
            let (mut dx, mut dy) = (p[0] - self.origin[0], p[1] - self.origin[1]);
            if !(dx.is_finite() && dy.is_finite()) {
                for (n, d) in self.next.iter_mut().zip(&self.delay) {
                    n[m] = d[m];
                }
                continue;
            }
            let r = dx.hypot(dy);
            if r > self.reach_m {
                let f = if r > 0.0 { self.reach_m / r } else { 0.0 };
                dx *= f;
                dy *= f;
            }
            for k in 0..WAVES {
                let [wx, wy] = self.wave_dir[k];
                // Rounded to the nearest sample by truncating a positive
                // number (|w·p| is within the reach, far below the bias):
                // a conversion, not a libm call.
                let v = wx * dx + wy * dy + 0.5 + ROUND_BIAS;
                let d = self.wave_base[k] - (v as isize - ROUND_BIAS as isize);
                self.next[k][m] = d.max(0) as usize;
            }
        }
        if !self.placed {
            self.delay = self.next;
            self.placed = true;
        }
    }

    /// One sub-block; `(done, total)` place it in the call's crossfade.
    fn sub_block(
        &mut self,
        input: &[f32],
        left: &mut [f32],
        right: &mut [f32],
        (done, total): (usize, usize),
    ) {
        let b = input.len();
        let n0 = self.n as usize;
        for (k, &x) in input.iter().enumerate() {
            let p = (n0 + k) & self.in_mask;
            let x = self.input_gain * x;
            let x = if x.is_finite() { x } else { 0.0 };
            self.input[p] = x;
            self.input[p + self.in_cap] = x;
        }
        // Line outputs (written at least one line length ago), attenuated.
        for i in 0..LINES {
            let from = (n0.wrapping_sub(self.len[i])) & self.mask;
            let g = self.gain[i];
            let (ring, work) = (&self.ring, &mut self.work);
            let src = &ring[i * 2 * self.cap + from..i * 2 * self.cap + from + b];
            for (y, &v) in work[i * SUB_BLOCK..i * SUB_BLOCK + b].iter_mut().zip(src) {
                *y = g * v;
            }
        }
        // Hadamard over the lines, in place (normalised below).
        let mut h = 1;
        while h < LINES {
            for i in (0..LINES).step_by(2 * h) {
                for j in i..i + h {
                    let (lo, hi) = self.work.split_at_mut((j + h) * SUB_BLOCK);
                    let a = &mut lo[j * SUB_BLOCK..j * SUB_BLOCK + b];
                    for (x, y) in a.iter_mut().zip(hi[..b].iter_mut()) {
                        let (s, d) = (*x + *y, *x - *y);
                        *x = s;
                        *y = d;
                    }
                }
            }
            h *= 2;
        }
        let norm = 1.0 / (LINES as f32).sqrt();
        // Add the delayed input; write the lines' new samples (contiguous
        // runs of the mirrored ring: at most two per copy).
        let p0 = n0 & self.mask;
        let first = b.min(self.cap - p0);
        for i in 0..LINES {
            let sign = self.sign[i];
            let lag = self.pre + self.input_delay[i];
            let from = n0.wrapping_sub(lag) & self.in_mask;
            let src = &self.input[from..from + b];
            let w = &mut self.work[i * SUB_BLOCK..i * SUB_BLOCK + b];
            for (y, &x) in w.iter_mut().zip(src) {
                *y = norm * *y + sign * x;
            }
            let base = i * 2 * self.cap;
            let ring = &mut self.ring[base..base + 2 * self.cap];
            ring[p0..p0 + first].copy_from_slice(&w[..first]);
            ring[p0 + self.cap..p0 + self.cap + first].copy_from_slice(&w[..first]);
            if first < b {
                let rest = b - first;
                ring[..rest].copy_from_slice(&w[first..]);
                ring[self.cap..self.cap + rest].copy_from_slice(&w[first..]);
            }
        }
        // Plane waves: each microphone hears a line at its own delay,
        // crossfaded over the call where it changed.
        let s = self.scale;
        let step = 1.0 / total as f32;
        let fade = &mut self.fade[..b];
        for (j, f) in fade.iter_mut().enumerate() {
            *f = (done + j + 1) as f32 * step;
        }
        for (m, out) in [&mut *left, &mut *right].into_iter().enumerate() {
            for (k, w) in self.waves.iter_mut().enumerate() {
                let line = (k % LINES) * 2 * self.cap;
                let (old, new) = (self.delay[k][m], self.next[k][m]);
                *w = Wave {
                    to: line + (n0.wrapping_sub(new) & self.mask),
                    was: line + (n0.wrapping_sub(old) & self.mask),
                    moved: old != new,
                };
            }
            add_waves(&self.ring, &self.waves, &self.fade[..b], s, &mut out[..b]);
        }
        self.n += b as u64;
    }
}

/// Where one plane wave reads its line in a sub-block, for one microphone.
#[derive(Debug, Clone, Copy, Default)]
struct Wave {
    /// Its first sample at this call's delay, index into the ring.
    to: usize,
    /// The same at the last call's delay.
    was: usize,
    /// Whether the delay changed (the sub-block then crossfades).
    moved: bool,
}

/// Adds every wave of `waves`, scaled by `s`, to `out`:
/// `out[j] += s·v` (or `s·(a + r·(c − a))` crossfading by `fade[j]`), the
/// waves added in their order, so bit for bit what one pass per wave over
/// `out` gives. The outputs are summed in registers, 16 at a time, then
/// 8 and one (32 at a time was slower).
fn add_waves(ring: &[f32], waves: &[Wave], fade: &[f32], s: f32, out: &mut [f32]) {
    let mut j = 0;
    j = wave_runs::<16>(ring, waves, fade, s, out, j);
    j = wave_runs::<8>(ring, waves, fade, s, out, j);
    wave_runs::<1>(ring, waves, fade, s, out, j);
}

/// [`add_waves`] from output `j` on, `N` at a time while `N` remain;
/// returns the first output not written.
#[inline(always)]
fn wave_runs<const N: usize>(
    ring: &[f32],
    waves: &[Wave],
    fade: &[f32],
    s: f32,
    out: &mut [f32],
    mut j: usize,
) -> usize {
    while out.len() - j >= N {
        let mut y = [0f32; N];
        y.copy_from_slice(&out[j..j + N]);
        let r = &fade[j..][..N];
        for w in waves {
            let to = &ring[w.to + j..][..N];
            if w.moved {
                let was = &ring[w.was + j..][..N];
                for (((y, &a), &c), &r) in y.iter_mut().zip(was).zip(to).zip(r) {
                    *y += s * (a + r * (c - a));
                }
            } else {
                for (y, &v) in y.iter_mut().zip(to) {
                    *y += s * v;
                }
            }
        }
        out[j..j + N].copy_from_slice(&y);
        j += N;
    }
    j
}

/// SplitMix64: the next value of `state`.
fn splitmix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A uniform draw in [0, 1).
fn unit(state: &mut u64) -> f64 {
    (splitmix(state) >> 11) as f64 / (1u64 << 53) as f64
}

fn is_prime(n: usize) -> bool {
    if n < 2 {
        return false;
    }
    let mut d = 2;
    while d * d <= n {
        if n % d == 0 {
            return false;
        }
        d += 1;
    }
    true
}

#[cfg(test)]
mod tests;
