//! Shoebox rooms: wall absorption from a reverberation time, and room impulse
//! responses by the image-source method (Allen and Berkley, 1979).
//!
//! Purpose: reverberant microphone signals for the accuracy benchmark, the
//! localizer tests and the simulator, without any external tool.
//!
//! Algorithm:
//! - Absorption. One energy absorption coefficient `α` for all six walls,
//!   chosen so that the room has the requested nominal RT60. Sabine (the
//!   default, as pyroomacoustics' `inverse_sabine`),
//!   `RT60 = 24·ln10·V / (c·S·α)`, or Eyring,
//!   `RT60 = 24·ln10·V / (−c·S·ln(1 − α))` (the decay of a ray that meets
//!   the mean `c·S/(4V)` walls per second). The pressure reflection
//!   coefficient is `β = sqrt(1 − α)`. Eyring needs less absorption for the
//!   same RT60, so its rooms are more reverberant. Caveat, measured with
//!   [`estimate_rt60_s`]: image-source responses of a shoebox decay more
//!   slowly than either formula predicts (rays that graze walls meet fewer
//!   of them than the mean, and their energy dominates the tail): T20 is
//!   about 1.4× the Sabine target and 1.5× the Eyring target for RT60
//!   0.4–0.6 s in 40–170 m³ rooms. Report measured RT60s beside nominal ones.
//! - Images. Per axis, the images of the source are `(1 − 2q)·s + 2·n·L`
//!   for `q ∈ {0, 1}` and integer `n`, having met the wall at 0 `|n − q|`
//!   times and the wall at `L` `|n|` times. Every combination of the three
//!   axes within `c·length_s` of the microphone contributes
//!   `β^(reflections) / (4π·r)` at delay `r / c`, written into the response
//!   as a band-limited impulse (a 32-tap Kaiser-windowed sinc, see
//!   [`super::fractional_delay`]), so fractional delays are exact in band.
//!
//! Invariants: responses are deterministic (no randomised image positions);
//! the direct path has amplitude `1/(4π·r)`; all inputs are checked and bad
//! ones return [`AcousticsError`], never a panic or an endless loop.

use super::AcousticsError;
use super::fractional_delay::SincTable;
#[cfg(test)]
use super::geometry::distance;
use super::geometry::{MicPair, Point3};

/// How the wall absorption is derived from a reverberation time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AbsorptionModel {
    /// Sabine's formula (as pyroomacoustics' `inverse_sabine`).
    #[default]
    Sabine,
    /// Eyring's formula (less absorption for the same RT60).
    Eyring,
}

/// `24·ln(10)`: the factor of the reverberation formulas.
const K_RT: f64 = 24.0 * std::f64::consts::LN_10;

/// Sabine's relation `T60·ᾱ = 24·ln10·V / (c·S)`, solved for whichever of
/// the two is given: the mean absorption `ᾱ` of a room with reverberation
/// time `given` (seconds), or the reverberation time, seconds, of a room
/// with mean absorption `given`. The one place the formula is written.
pub(crate) fn sabine(volume_m3: f64, surface_m2: f64, given: f64, speed_of_sound_mps: f64) -> f64 {
    K_RT * volume_m3 / (speed_of_sound_mps * surface_m2 * given)
}

/// A rectangular room with one corner at the origin and walls of equal
/// absorption.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShoeboxRoom {
    dims_m: [f64; 3],
    beta: f64,
}

/// Parameters of an impulse response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RirParams {
    /// Sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Speed of sound, m/s.
    pub speed_of_sound_mps: f64,
    /// Length of the response, seconds (images arriving later are dropped).
    pub length_s: f64,
    /// Half-length of the band-limited impulse written per image, samples.
    pub kernel_half: usize,
}

impl RirParams {
    /// 48 kHz-style defaults for a response of `length_s` at `sample_rate_hz`
    /// with sound at 343 m/s.
    pub fn new(sample_rate_hz: f64, length_s: f64) -> Self {
        RirParams {
            sample_rate_hz,
            speed_of_sound_mps: 343.0,
            length_s,
            kernel_half: 16,
        }
    }
}

fn check_dims(dims_m: [f64; 3]) -> Result<(), AcousticsError> {
    if dims_m.iter().all(|d| d.is_finite() && *d > 0.0) {
        Ok(())
    } else {
        Err(AcousticsError::InvalidRoom(format!(
            "dimensions must be finite and > 0, got {dims_m:?}"
        )))
    }
}

impl ShoeboxRoom {
    /// A room of `dims_m` (x, y, z lengths, metres) whose walls reflect with
    /// pressure coefficient `beta ∈ [0, 1]` (0: anechoic, only the direct
    /// path).
    pub(crate) fn with_reflection(dims_m: [f64; 3], beta: f64) -> Result<Self, AcousticsError> {
        check_dims(dims_m)?;
        if !(0.0..=1.0).contains(&beta) {
            return Err(AcousticsError::InvalidRoom(format!(
                "reflection coefficient must be in [0, 1], got {beta}"
            )));
        }
        Ok(ShoeboxRoom { dims_m, beta })
    }

    /// An anechoic room (free field inside the box).
    pub fn anechoic(dims_m: [f64; 3]) -> Result<Self, AcousticsError> {
        Self::with_reflection(dims_m, 0.0)
    }

    /// A room whose reverberation time is `rt60_s` for sound at `speed_mps`
    /// under `model`. `rt60_s = 0` gives an anechoic room.
    pub fn with_rt60(
        dims_m: [f64; 3],
        rt60_s: f64,
        speed_mps: f64,
        model: AbsorptionModel,
    ) -> Result<Self, AcousticsError> {
        check_dims(dims_m)?;
        if rt60_s == 0.0 {
            return Self::anechoic(dims_m);
        }
        let alpha = absorption_for_rt60(dims_m, rt60_s, speed_mps, model)?;
        Self::with_reflection(dims_m, (1.0 - alpha).sqrt())
    }

    /// Room dimensions, metres.
    pub fn dims_m(&self) -> [f64; 3] {
        self.dims_m
    }

    /// Whether `p` lies strictly inside the room.
    pub(crate) fn contains(&self, p: Point3) -> bool {
        (0..3).all(|i| p[i] > 0.0 && p[i] < self.dims_m[i])
    }

    #[cfg(test)]
    /// The RT60 that `model` predicts for this room, seconds (0 when
    /// anechoic, infinite when the walls do not absorb).
    pub(crate) fn rt60_s(&self, speed_mps: f64, model: AbsorptionModel) -> f64 {
        let (v, s) = volume_surface(self.dims_m);
        let alpha = 1.0 - self.beta * self.beta;
        match model {
            AbsorptionModel::Eyring => K_RT * v / (-speed_mps * s * (1.0 - alpha).ln()),
            AbsorptionModel::Sabine => sabine(v, s, alpha, speed_mps),
        }
        .max(0.0)
    }

    /// The impulse response from `source` to `mic`.
    pub fn impulse_response(
        &self,
        source: Point3,
        mic: Point3,
        p: &RirParams,
    ) -> Result<Vec<f32>, AcousticsError> {
        let table = SincTable::new(p.kernel_half);
        self.impulse_response_with(source, mic, p, &table)
    }

    fn impulse_response_with(
        &self,
        source: Point3,
        mic: Point3,
        p: &RirParams,
        table: &SincTable,
    ) -> Result<Vec<f32>, AcousticsError> {
        check_params(p)?;
        for (what, pt) in [("source", source), ("microphone", mic)] {
            if !self.contains(pt) {
                return Err(AcousticsError::OutsideRoom(format!(
                    "{what} at {pt:?} is not inside the room {:?}",
                    self.dims_m
                )));
            }
        }
        let fs = p.sample_rate_hz;
        let c = p.speed_of_sound_mps;
        let n_len = (p.length_s * fs).ceil() as usize + 1;
        let max_r = p.length_s * c;
        let mut h = vec![0.0f32; n_len];
        let half = table.half();
        let mut taps = vec![0.0f32; 2 * half];
        // Per axis: (offset from the microphone, gain) of every image
        // coordinate within max_r.
        let axes: Vec<Vec<(f64, f64)>> = (0..3)
            .map(|a| self.axis_images(source[a], mic[a], self.dims_m[a], max_r))
            .collect();
        for &(dx, gx) in &axes[0] {
            for &(dy, gy) in &axes[1] {
                let dxy2 = dx * dx + dy * dy;
                if dxy2 > max_r * max_r {
                    continue;
                }
                for &(dz, gz) in &axes[2] {
                    let g = gx * gy * gz;
                    if g == 0.0 {
                        continue;
                    }
                    let r = (dxy2 + dz * dz).sqrt().max(1e-3);
                    if r > max_r {
                        continue;
                    }
                    let amp = (g / (4.0 * std::f64::consts::PI * r)) as f32;
                    let delay = r / c * fs;
                    let whole = delay.floor();
                    table.taps(delay - whole, &mut taps);
                    let first = whole as i64 - half as i64 + 1;
                    for (t, &w) in taps.iter().enumerate() {
                        let n = first + t as i64;
                        if n >= 0 && (n as usize) < n_len {
                            h[n as usize] += amp * w;
                        }
                    }
                }
            }
        }
        Ok(h)
    }

    /// Image coordinates along one axis, relative to the microphone, with
    /// their reflection gains `β^(reflections)`.
    fn axis_images(&self, s: f64, m: f64, len: f64, max_r: f64) -> Vec<(f64, f64)> {
        let n_max = (max_r / (2.0 * len)).ceil() as i64 + 1;
        let mut out = Vec::new();
        for n in -n_max..=n_max {
            for q in 0..=1i64 {
                let x = (1 - 2 * q) as f64 * s + 2.0 * n as f64 * len;
                let d = x - m;
                if d.abs() > max_r {
                    continue;
                }
                let refl = (n - q).unsigned_abs() + n.unsigned_abs();
                let g = if refl == 0 {
                    1.0
                } else {
                    self.beta.powi(refl.min(i32::MAX as u64) as i32)
                };
                out.push((d, g));
            }
        }
        out
    }

    /// The signals of a static scene: `signal` played at `source`, heard by
    /// both microphones of `mics` (left, right), each `signal.len()` long.
    pub fn render_pair(
        &self,
        signal: &[f32],
        source: Point3,
        mics: &MicPair,
        p: &RirParams,
    ) -> Result<[Vec<f32>; 2], AcousticsError> {
        let table = SincTable::new(p.kernel_half);
        let hl = self.impulse_response_with(source, mics.left, p, &table)?;
        let hr = self.impulse_response_with(source, mics.right, p, &table)?;
        let mut l = super::convolve::convolve(signal, &hl);
        let mut r = super::convolve::convolve(signal, &hr);
        l.truncate(signal.len());
        r.truncate(signal.len());
        Ok([l, r])
    }
}

fn check_params(p: &RirParams) -> Result<(), AcousticsError> {
    let ok = p.sample_rate_hz.is_finite()
        && p.sample_rate_hz > 0.0
        && p.speed_of_sound_mps.is_finite()
        && p.speed_of_sound_mps > 0.0
        && p.length_s.is_finite()
        && p.length_s > 0.0
        && p.length_s * p.sample_rate_hz < 1e8
        && p.kernel_half >= 1;
    if ok {
        Ok(())
    } else {
        Err(AcousticsError::InvalidParams(format!("{p:?}")))
    }
}

fn volume_surface(d: [f64; 3]) -> (f64, f64) {
    (
        d[0] * d[1] * d[2],
        2.0 * (d[0] * d[1] + d[1] * d[2] + d[0] * d[2]),
    )
}

/// The wall absorption coefficient `α` that gives `rt60_s` in a room of
/// `dims_m` for sound at `speed_mps` under `model`.
pub(crate) fn absorption_for_rt60(
    dims_m: [f64; 3],
    rt60_s: f64,
    speed_mps: f64,
    model: AbsorptionModel,
) -> Result<f64, AcousticsError> {
    check_dims(dims_m)?;
    if !(rt60_s.is_finite() && rt60_s > 0.0 && speed_mps.is_finite() && speed_mps > 0.0) {
        return Err(AcousticsError::InvalidParams(format!(
            "RT60 {rt60_s} s and speed {speed_mps} m/s must be finite and > 0"
        )));
    }
    let (v, s) = volume_surface(dims_m);
    let x = sabine(v, s, rt60_s, speed_mps);
    let alpha = match model {
        AbsorptionModel::Eyring => 1.0 - (-x).exp(),
        AbsorptionModel::Sabine => x,
    };
    if alpha >= 1.0 {
        return Err(AcousticsError::InvalidParams(format!(
            "RT60 {rt60_s} s is too short for a {dims_m:?} m room under {model:?}"
        )));
    }
    Ok(alpha)
}

/// The RT60 of an impulse response by Schroeder backward integration: the
/// decay of the energy-decay curve between −5 and −25 dB, fitted by least
/// squares and extrapolated to 60 dB (T20). `None` when the response does
/// not decay by 25 dB.
pub fn estimate_rt60_s(h: &[f32], sample_rate_hz: f64) -> Option<f64> {
    let mut edc = vec![0.0f64; h.len()];
    let mut acc = 0.0;
    for i in (0..h.len()).rev() {
        acc += f64::from(h[i]) * f64::from(h[i]);
        edc[i] = acc;
    }
    let total = *edc.first()?;
    if total <= 0.0 {
        return None;
    }
    let (mut n, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (i, &e) in edc.iter().enumerate() {
        let db = 10.0 * (e / total).log10();
        if (-25.0..=-5.0).contains(&db) {
            let t = i as f64 / sample_rate_hz;
            n += 1.0;
            sx += t;
            sy += db;
            sxx += t * t;
            sxy += t * db;
        }
    }
    if n < 10.0 {
        return None;
    }
    let slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);
    (slope < 0.0).then(|| -60.0 / slope)
}

#[cfg(test)]
mod tests {
    use super::*;

    const FS: f64 = 48_000.0;

    #[test]
    fn direct_path_has_the_right_delay_and_amplitude() {
        let room = ShoeboxRoom::anechoic([6.0, 5.0, 3.0]).unwrap();
        let src = [1.0, 1.0, 1.0];
        let mic = [3.0, 2.5, 1.2];
        let h = room
            .impulse_response(src, mic, &RirParams::new(FS, 0.05))
            .unwrap();
        let r = distance(src, mic);
        let (imax, vmax) = h
            .iter()
            .enumerate()
            .fold((0, 0.0f32), |a, (i, &v)| if v > a.1 { (i, v) } else { a });
        assert_eq!(imax, (r / 343.0 * FS).round() as usize);
        // The band-limited impulse's peak is at most the amplitude.
        let amp = 1.0 / (4.0 * std::f64::consts::PI * r);
        assert!(f64::from(vmax) <= amp * 1.001 && f64::from(vmax) > 0.6 * amp);
        // Its samples sum to the amplitude (unity DC gain of the kernel).
        let sum: f64 = h.iter().map(|&v| f64::from(v)).sum();
        assert!((sum - amp).abs() < 0.01 * amp, "{sum} vs {amp}");
    }

    #[test]
    fn first_order_floor_reflection_arrives_where_geometry_says() {
        let beta = 0.9;
        let room = ShoeboxRoom::with_reflection([20.0, 20.0, 20.0], beta).unwrap();
        let src = [10.0, 10.0, 1.0];
        let mic = [12.0, 10.0, 0.5];
        let h = room
            .impulse_response(src, mic, &RirParams::new(FS, 0.02))
            .unwrap();
        // Image in the floor (z = 0): z → −1.0.
        let r1 = distance([10.0, 10.0, -1.0], mic);
        let n1 = (r1 / 343.0 * FS).round() as usize;
        let peak = h[n1 - 3..n1 + 4].iter().fold(0.0f32, |a, &v| a.max(v));
        let amp = beta / (4.0 * std::f64::consts::PI * r1);
        assert!(
            (f64::from(peak) - amp).abs() < 0.35 * amp,
            "{peak} vs {amp}"
        );
    }

    #[test]
    fn schroeder_estimate_recovers_a_known_exponential_decay() {
        // Noise under an envelope that falls 60 dB in `rt` seconds.
        let fs = 16_000.0;
        for rt in [0.2, 0.5, 0.9] {
            let noise = super::super::signal::white_noise(5, (fs * rt * 1.5) as usize, 1.0);
            let h: Vec<f32> = noise
                .iter()
                .enumerate()
                .map(|(i, &v)| v * 10f32.powf(-3.0 * i as f32 / (fs * rt) as f32))
                .collect();
            let got = estimate_rt60_s(&h, fs).unwrap();
            assert!((got - rt).abs() < 0.03 * rt, "{rt}: {got}");
        }
        assert_eq!(estimate_rt60_s(&[0.0; 100], fs), None);
    }

    #[test]
    fn image_source_decay_grows_with_the_target_and_exceeds_it_moderately() {
        // The known image-source behaviour (see the module header): the
        // measured T20 grows with the nominal RT60 and exceeds it, but by
        // less than 1.7×.
        for model in [AbsorptionModel::Sabine, AbsorptionModel::Eyring] {
            let mut last = 0.0;
            for &rt in &[0.2, 0.4, 0.6] {
                let room = ShoeboxRoom::with_rt60([6.0, 4.5, 3.0], rt, 343.0, model).unwrap();
                assert!((room.rt60_s(343.0, model) - rt).abs() < 1e-9);
                let h = room
                    .impulse_response(
                        [1.3, 1.1, 1.4],
                        [4.1, 3.0, 0.4],
                        &RirParams::new(16_000.0, rt * 1.5),
                    )
                    .unwrap();
                let got = estimate_rt60_s(&h, 16_000.0).unwrap();
                assert!(
                    got > last && got > 0.85 * rt && got < 1.7 * rt,
                    "{model:?} {rt}: {got}"
                );
                last = got;
            }
        }
    }

    #[test]
    fn eyring_absorbs_less_than_sabine() {
        let d = [5.0, 4.0, 3.0];
        let e = absorption_for_rt60(d, 0.3, 343.0, AbsorptionModel::Eyring).unwrap();
        let s = absorption_for_rt60(d, 0.3, 343.0, AbsorptionModel::Sabine).unwrap();
        assert!(e < s && s < 1.0, "{s} {e}");
    }

    #[test]
    fn bad_input_is_an_error() {
        assert!(ShoeboxRoom::anechoic([0.0, 1.0, 1.0]).is_err());
        assert!(ShoeboxRoom::with_reflection([1.0, 1.0, 1.0], 1.5).is_err());
        assert!(
            ShoeboxRoom::with_rt60([5.0, 4.0, 3.0], 0.01, 343.0, AbsorptionModel::Sabine).is_err()
        );
        assert!(
            ShoeboxRoom::with_rt60([5.0, 4.0, 3.0], f64::NAN, 343.0, AbsorptionModel::Eyring)
                .is_err()
        );
        let room = ShoeboxRoom::anechoic([5.0, 4.0, 3.0]).unwrap();
        let p = RirParams::new(FS, 0.1);
        assert!(
            room.impulse_response([6.0, 1.0, 1.0], [1.0, 1.0, 1.0], &p)
                .is_err()
        );
        let bad = RirParams {
            length_s: f64::INFINITY,
            ..p
        };
        assert!(
            room.impulse_response([1.0, 1.0, 1.0], [2.0, 1.0, 1.0], &bad)
                .is_err()
        );
    }
}
