//! Bearing-only source position estimation in the odometry frame: where
//! the (static) sound source is, from the bearings the robot hears while
//! it moves.
//!
//! Purpose: the level-based distance (eq. 8, `Estimate::distance_m`) is
//! badly biased in reverberant rooms (at RT60 0.6 s a source at 3 m reads
//! 0.9 m), because the reverberant energy adds to the direct sound. The
//! direction is much more robust. A static source seen from several robot
//! poses is a triangulation problem (bearing-only target motion analysis):
//! this module estimates the source position `s = (x, y)` in the odometry
//! frame of [`super::odometry`], so the estimate survives sound blockage
//! (the position stays fixed in that frame; its robot-frame bearing and
//! range follow the pose) and the level range is only a weak prior.
//!
//! Algorithm: a particle filter with a fixed number of particles
//! `(s_i, w_i)` (position in the odometry frame, weight), allocated in
//! [`SourceTrack::new`]. Per accepted hop with pose `p`, bearing ψ,
//! coherence γ and optional level range `r_ℓ`:
//!
//! 1. Measurement `z = sin ψ`. Two microphones on the robot's y axis measure
//!    only `sin ψ` (eq. 5): a source at θ behind sounds like `π − θ`. The
//!    measurement is therefore taken on `sin`, which is the same for both
//!    and for a bearing already flipped by `front_back`.
//! 2. Initialisation, after the first `init_hops` hops (and
//!    re-initialisation, step 7), from the one of the last `init_hops` hops
//!    with the median `z` (a reflection on the first hop would otherwise
//!    seed a wrong ray, and its mirror can stay consistent with later
//!    bearings: then no evidence ever exposes it), from that hop's pose:
//!    half the particles on the measured
//!    ray `θ_i = asin(z + σ_z n_i)` (front), half on its mirror `π − θ_i`
//!    (back), ranges stratified log-uniformly over
//!    `[range_min_m, range_max_m]`, equal weights. The two hypotheses
//!    (modes) are the particles in front of and behind the current pose
//!    (`x_r > 0`, `x_r ≤ 0`): the two-microphone ambiguity is exactly a
//!    mirror across the robot's lateral axis, so motion moves mass between
//!    the sides and no labels are needed.
//! 3. Bearing likelihood, for the particle's robot-frame position
//!    `(x_r, y_r) = p.to_robot(s_i)` and `ẑ_i = y_r / √(x_r² + y_r²)`:
//!    `ℓ_i = (1 − ε)·N(z; ẑ_i, σ_z) + ε/2` — a Gaussian on `sin ψ` (the ITD
//!    is linear in `sin ψ`, so its noise is roughly constant there) plus a
//!    uniform outlier floor on `[−1, 1]` for reflections (uniform in `z`,
//!    not in ψ: a simplification). `w_i ← w_i ℓ_i`.
//! 4. Level term, in log-range: with `ρ_i = ln |s_i − p|`, the per-hop
//!    log-likelihood `λ_i = max(−½((ln r_ℓ − ρ_i)/σ_ρ(γ))², −8)` (clipped
//!    at 4σ: a level that disagrees wildly is treated as an outlier). The
//!    level error is dominated by a slowly varying bias (reverberation), so
//!    hops must not count as independent: the level factor is the
//!    normalised exponential average `F_i = exp(A_i/D)`,
//!    `A_i ← (1 − β)A_i + βλ_i`, `D ← (1 − β)D + β` with
//!    `β = 1/level_memory_hops`. The level thus weighs at most ONE
//!    measurement's worth, however long a bias persists; the average only
//!    smooths the level's hop-to-hop noise. (A long memory would also
//!    reward positions whose range stayed consistent with the level as the
//!    robot moved, a weak front/back cue when driving straight, but it
//!    shifts the mirror hypothesis's range: the default is short.) A hop
//!    without a level (or with γ ≤ γ_off) adds `λ = 0` to the average: the
//!    term fades. The weight `w_i` (which
//!    steers resampling) carries only the defensive proposal factor
//!    `G_i = max(F_i, e^−2)`; the output weighs the particles by
//!    `w_i F_i/G_i` (importance weights for the posterior ∝ bearings ×
//!    level). So the level concentrates the cloud where the bearings give
//!    no range (driving straight at the source), but a region the level
//!    calls implausible keeps e^−2 of its density instead of e^−8: when a
//!    biased level contradicts the bearings, resampling has not thrown away
//!    the particles where the bearings will point (a particle filter cannot
//!    bring back particles it has resampled away). The floor e^−2 is a
//!    fixed choice, not tuned.
//! 5. Coherence → σ_ρ: `σ_ρ(γ) = σ_min·(1 − γ_off)/(γ − γ_off)` for
//!    `γ > γ_off`, uninformative at and below `γ_off`. So σ_ρ = σ_min in the
//!    free field (γ = 1) and grows without bound as the field becomes
//!    diffuse. Sanity check, not a fit: in a crude model where the coherence
//!    is the direct share of the energy, the level range reads `r·√γ`, a
//!    log bias of `½ ln γ`; the defaults (σ_min = 0.15, γ_off = 0.2) keep
//!    σ_ρ above that bias for every γ. These constants are NOT tuned on any
//!    benchmark case. (Correcting the level by `1/√γ` is possible but not
//!    done: the model is crude and noise lowers γ as well.)
//! 6. Normalise `w`; if the effective sample size `1/Σw²` falls below
//!    `resample_ess_fraction·N`, systematic resampling, then regularisation
//!    (Liu–West, per side m of the pose): `s ← a·s + (1 − a)·μ_m + L_m n`,
//!    `a = √(1 − h²)`, `L_m L_mᵀ = h²C_m + f²I` (h = `roughen_bandwidth`,
//!    μ_m, C_m the side's weighted mean and covariance before resampling).
//!    This keeps each side's first two moments (plus `f²`), so those of the
//!    whole cloud too, without smearing the front hypothesis into the back
//!    one, and never leaves identical particles. `f` is the only process
//!    noise of the static source, and it has a physical scale: the
//!    odometry's drift over the path driven since the last resample,
//!    `f² = f₀² + (δ·d)²` (δ = `drift_per_m`, d the distance between the
//!    hops' poses summed, f₀ = `roughen_floor_m`, a numerical floor of
//!    0.1 mm that only keeps particles distinct while the robot stands).
//!    A noise per resample instead (5 mm, the first design) let a cloud
//!    next to the robot follow it: near the robot the bearing to a static
//!    point changes by d/r for a step d, so a cloud that moves as far as
//!    the robot explains every bearing (seen in the closed loop,
//!    `simulate --scenario table2-high-p1-s45`: a cloud 0.1 m from the
//!    robot for 28 s while it drove 1.5 m; BENCHMARKS.md, "The source
//!    estimate reported"). A
//!    source that drifts only as the odometry does cannot keep up with the
//!    robot, so such a cloud stops explaining the hops and step 7
//!    re-initialises it. The noise `n` is an Irwin–Hall approximation of
//!    a normal from an internal SplitMix64 generator seeded by the caller:
//!    runs are deterministic.
//! 7. Lost detection: the posterior probability that the hop was an
//!    outlier under the current cloud, `(ε/2)/Σ w_i ℓ_i`, is averaged over
//!    `lost_memory_hops`; above `lost_outlier_fraction` the cloud no longer
//!    explains the bearings (a burst of reflections seeded it, or it
//!    converged wrongly) and it is re-initialised as in step 2 (counted in
//!    [`SourceTrackStats::reinits`]).
//!
//! Output ([`SourceEstimate`], after every accepted hop), all with the
//! weights `w_i F_i/G_i`: the dominant side's particles, joined by those of
//! the other side inside its 3σ ellipse (one cluster straddling the
//! lateral axis when the source is abeam: there front and back agree);
//! their weighted mean and covariance in the odometry frame and their
//! mass (`mode_probability`); the probability that the source is in front
//! of the hop's pose (`front_probability`); and whether the range is
//! observable enough (range σ / range below `observable_rel_sigma`).
//!
//! Observability, honestly: bearings give the direction at once and the
//! range only through parallax. Range information grows with the bearing
//! change the motion causes, roughly with the lateral displacement
//! relative to the range. Driving straight at (or away from) the source
//! gives almost none: the bearing stays 0 for every range, and for both
//! front and back. Worse, the mirror image behind then even gains weight
//! (the wedge of bearing-consistent positions narrows in front as the
//! robot approaches and widens behind), so front/back stays unresolved or
//! leans to the back: a turn, a lateral offset or the pilot's own
//! front/back test must settle it. Turning on the spot resolves front/back
//! (the mirror image turns the other way) but not the range. Only the level
//! prior can give range in those cases, and only to its own σ_ρ(γ) (one
//! measurement's worth); `range_observable` is false without it, so the
//! navigation can add lateral motion. The source is assumed static;
//! odometry drift looks like a slowly moving source and is absorbed only
//! through the regularisation jitter.
//!
//! Invariants: pure (no I/O, no clock, no logging); [`SourceTrack::update`]
//! does not allocate (all storage is allocated in `new`; checked with the
//! counting allocator in `benches/source_track.rs`, which owns its global
//! allocator); the likelihoods' `exp` and the level's `ln` run in single
//! precision (speed; ample for weights); a hop with a
//! non-finite (or, for the level, non-positive) input or a pose beyond
//! [`MAX_POSE_M`] is ignored and counted ([`SourceTrackStats::rejected`]),
//! so every particle, weight and estimate stays finite.

use super::odometry::OdomPose;

/// Pose coordinates beyond this magnitude (m) are rejected as malformed.
pub(crate) const MAX_POSE_M: f64 = 1.0e6;

/// The per-hop level log-likelihood is clipped here (4σ).
const LEVEL_LOG_FLOOR: f64 = -8.0;

/// e^−2: the level factor's floor in the proposal (header, step 4).
const LEVEL_PROPOSAL_MIN: f64 = 0.135_335_283_236_612_7;

/// Below this squared range (m²) a particle's bearing is undefined.
const MIN_RANGE2_M2: f64 = 1.0e-12;

mod config;
pub use config::{MAX_INIT_HOPS, MAX_PARTICLES, SourceTrackConfig, SourceTrackError};

/// One localizer hop, as the estimator reads it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// The robot's pose (odometry frame) at the hop.
    pub pose: OdomPose,
    /// Bearing ψ, rad, robot frame (REP-103: positive on the left). Only
    /// `sin ψ` is used, so a bearing in [−π/2, π/2] and its front/back flip
    /// `π − ψ` are the same measurement.
    pub bearing_rad: f64,
    /// Interaural coherence in [0, 1] (1: free field). Values outside are
    /// clamped.
    pub coherence: f64,
    /// Level range r_d (eq. 8), m, if calibrated; must be > 0.
    pub level_range_m: Option<f64>,
}

/// What [`SourceTrack::update`] did with a hop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// A non-finite or malformed input: ignored, state untouched.
    Rejected,
    /// Accepted and remembered; fewer than `init_hops` hops so far, no
    /// estimate yet.
    Collecting,
    /// The first estimate, after `init_hops` accepted hops (counted from
    /// the start or from `SourceTrack::reset`, test-only).
    Initialised,
    /// The cloud no longer explained the bearings: re-initialised.
    Reinitialised,
    /// A regular update.
    Updated,
}

/// Counters the caller can read (and turn into `rt::Counter`s).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SourceTrackStats {
    /// Hops used.
    pub accepted: u64,
    /// Hops ignored for a non-finite or malformed input.
    pub rejected: u64,
    /// Re-initialisations after the cloud was lost.
    pub reinits: u64,
    /// Resampling steps.
    pub resamples: u64,
}

/// The estimate after the last accepted hop. All positions in the odometry
/// frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SourceEstimate {
    /// Mean x of the dominant hypothesis, m.
    pub x_m: f64,
    /// Mean y of the dominant hypothesis, m.
    pub y_m: f64,
    /// Its covariance `[[σ_xx², σ_xy], [σ_xy, σ_yy²]]`, m².
    pub cov_m2: [[f64; 2]; 2],
    /// Probability of the dominant hypothesis: the mass of the dominant side
    /// of `pose` plus the other side's mass inside its 3σ ellipse. About 0.5
    /// means front/back is unresolved.
    pub mode_probability: f64,
    /// Probability that the source is in front (`x_r > 0`) of `pose`, over
    /// all particles (see `SourceTrack::front_probability`, test-only, for another
    /// pose).
    pub front_probability: f64,
    /// Whether the range σ from `pose` is below `observable_rel_sigma` times
    /// the range.
    pub range_observable: bool,
    /// The pose of the hop this estimate was made at.
    pub pose: OdomPose,
}

impl SourceEstimate {
    fn offset(&self, pose: &OdomPose) -> (f64, f64) {
        (self.x_m - pose.x_m, self.y_m - pose.y_m)
    }

    /// Distance from `pose` to the estimated source, m.
    pub(crate) fn range_m(&self, pose: &OdomPose) -> f64 {
        let (dx, dy) = self.offset(pose);
        dx.hypot(dy)
    }

    /// Bearing of the estimated source from `pose`, robot frame, rad, in
    /// (−π, π] (front/back resolved by the dominant hypothesis).
    pub(crate) fn bearing_rad(&self, pose: &OdomPose) -> f64 {
        let (xr, yr) = pose.to_robot(self.x_m, self.y_m);
        yr.atan2(xr)
    }

    /// Standard deviation of [`Self::range_m`]: the covariance projected on
    /// the line of sight from `pose`, m.
    pub(crate) fn range_sigma_m(&self, pose: &OdomPose) -> f64 {
        let (dx, dy) = self.offset(pose);
        let r = dx.hypot(dy);
        if r < 1e-9 {
            return (self.cov_m2[0][0] + self.cov_m2[1][1]).max(0.0).sqrt();
        }
        quad(&self.cov_m2, dx / r, dy / r).sqrt()
    }

    #[cfg(test)]
    /// Standard deviation of [`Self::bearing_rad`]: the covariance across
    /// the line of sight over the range, rad.
    pub(crate) fn bearing_sigma_rad(&self, pose: &OdomPose) -> f64 {
        let (dx, dy) = self.offset(pose);
        let r = dx.hypot(dy);
        if r < 1e-9 {
            return std::f64::consts::PI;
        }
        quad(&self.cov_m2, -dy / r, dx / r).sqrt() / r
    }

    /// [`Self::range_sigma_m`] over [`Self::range_m`] (∞ at the source).
    pub(crate) fn range_rel_sigma(&self, pose: &OdomPose) -> f64 {
        let r = self.range_m(pose);
        if r < 1e-9 {
            f64::INFINITY
        } else {
            self.range_sigma_m(pose) / r
        }
    }
}

/// The estimate as seen from one pose (the robot's now): what the status,
/// `subscribe`, the recordings and the plots report. Positions in the
/// odometry frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SourceView {
    /// Estimated source x, m.
    pub x_m: f64,
    /// Estimated source y, m.
    pub y_m: f64,
    /// Its covariance, m² (as [`SourceEstimate::cov_m2`]).
    pub cov_m2: [[f64; 2]; 2],
    /// Distance from the pose to the estimated source, m.
    pub range_m: f64,
    /// Its standard deviation (the covariance on the line of sight), m.
    pub range_sigma_m: f64,
    /// Bearing of the estimated source from the pose, rad, (−π, π], robot
    /// frame (REP-103: left positive; front/back resolved).
    pub bearing_rad: f64,
    /// [`SourceEstimate::mode_probability`].
    pub mode_probability: f64,
    /// [`SourceEstimate::front_probability`] (at the last hop's pose).
    pub front_probability: f64,
    /// Whether `range_sigma_m` is below `observable_rel_sigma` times
    /// `range_m` at this pose.
    pub range_observable: bool,
    /// Hops the estimator has used ([`SourceTrackStats::accepted`]).
    pub hops: u64,
    /// Its re-initialisations ([`SourceTrackStats::reinits`]).
    pub reinits: u64,
}

/// `uᵀ C u` for `u = (a, b)`, never negative.
fn quad(c: &[[f64; 2]; 2], a: f64, b: f64) -> f64 {
    (a * a * c[0][0] + 2.0 * a * b * c[0][1] + b * b * c[1][1]).max(0.0)
}

/// SplitMix64 (Steele, Lea, Flood 2014): small, fast, good enough here.
#[derive(Debug, Clone)]
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in the open interval (0, 1).
    fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
    }

    /// Approximately standard normal: the sum of four 16-bit uniforms
    /// (Irwin–Hall), scaled to unit variance; bounded at ±2√3.
    fn normal(&mut self) -> f64 {
        let b = self.next_u64();
        let part = |k: u32| ((b >> (16 * k)) & 0xFFFF) as u32;
        let s = part(0) + part(1) + part(2) + part(3);
        // Mean 4·65535/2, variance 4·(65536² − 1)/12 ≈ 65536²/3.
        (f64::from(s) - 131_070.0) * (3.0_f64.sqrt() / 65_536.0)
    }
}

/// One particle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Particle {
    x_m: f64,
    y_m: f64,
    /// Normalised weight.
    w: f64,
    /// The level term's raw exponential average `A_i` (≤ 0).
    level_acc: f64,
    /// The proposal's level factor `G_i = max(F_i, e^−2)`, with
    /// `F_i = exp(A_i/D)` (1 without a level).
    level_g: f64,
    /// The output's level factor `F_i/G_i`.
    level_out: f64,
}

impl Particle {
    /// `w_i F_i/G_i`, not normalised.
    fn output_weight(&self) -> f64 {
        self.w * self.level_out
    }
}

/// A mean `(x, y)` and a 2×2 covariance.
type MeanCov = ((f64, f64), [[f64; 2]; 2]);

/// Weighted first and second moments of a set of particles, about an
/// origin.
#[derive(Debug, Clone, Copy, Default)]
struct Moments {
    w: f64,
    x: f64,
    y: f64,
    xx: f64,
    xy: f64,
    yy: f64,
}

impl Moments {
    fn add(&mut self, w: f64, x: f64, y: f64) {
        self.w += w;
        self.x += w * x;
        self.y += w * y;
        self.xx += w * x * x;
        self.xy += w * x * y;
        self.yy += w * y * y;
    }

    /// Mean and covariance (None without mass).
    fn mean_cov(&self) -> Option<MeanCov> {
        if self.w.is_nan() || self.w <= 1e-300 {
            return None;
        }
        let (mx, my) = (self.x / self.w, self.y / self.w);
        let sxx = (self.xx / self.w - mx * mx).max(0.0);
        let syy = (self.yy / self.w - my * my).max(0.0);
        let sxy = self.xy / self.w - mx * my;
        // Keep it positive semi-definite despite rounding.
        let lim = (sxx * syy).sqrt();
        Some((
            (mx, my),
            [[sxx, sxy.clamp(-lim, lim)], [sxy.clamp(-lim, lim), syy]],
        ))
    }
}

/// A validated hop.
#[derive(Debug, Clone, Copy, Default)]
struct Hop {
    pose: OdomPose,
    z: f64,
    /// `(ln r_ℓ, 1/σ_ρ)` when the level is informative.
    level: Option<(f64, f64)>,
}

/// The estimator. Build with [`SourceTrack::new`] off the real-time path.
#[derive(Debug, Clone)]
pub struct SourceTrack {
    cfg: SourceTrackConfig,
    particles: Vec<Particle>,
    scratch: Vec<Particle>,
    rng: SplitMix64,
    /// Average outlier probability of the recent hops.
    lost_avg: f64,
    /// The level average's normaliser `D`.
    level_norm: f64,
    /// Whether any particle carries a level term.
    level_active: bool,
    /// Path driven between the accepted hops' poses since the last
    /// resample or initialisation, m (step 6's `d`).
    travelled_m: f64,
    /// The last accepted hop's pose.
    last_pose: Option<OdomPose>,
    /// The last `init_hops` accepted hops (a ring).
    recent: [Hop; MAX_INIT_HOPS],
    recent_len: usize,
    recent_next: usize,
    estimate: Option<SourceEstimate>,
    stats: SourceTrackStats,
}

impl SourceTrack {
    /// A tracker with no estimate yet; `seed` makes the run reproducible.
    /// Allocates the particle storage (the only allocation), for exactly
    /// `config.particles`.
    pub fn new(config: &SourceTrackConfig, seed: u64) -> Result<SourceTrack, SourceTrackError> {
        let mut t = SourceTrack::with_capacity(config.particles, seed);
        t.reconfigure(config)?;
        Ok(t)
    }

    /// A tracker with storage for up to `capacity` particles (at least 1,
    /// at most [`MAX_PARTICLES`]) on the default parameters (their
    /// particle count capped at `capacity`), so that [`Self::reconfigure`]
    /// can change the count later without allocating. The only allocation.
    pub(crate) fn with_capacity(capacity: usize, seed: u64) -> SourceTrack {
        let capacity = capacity.clamp(1, MAX_PARTICLES);
        let mut cfg = SourceTrackConfig::default();
        cfg.particles = cfg.particles.min(capacity);
        let storage = || {
            let mut v = Vec::with_capacity(capacity);
            v.resize(cfg.particles, Particle::default());
            v
        };
        SourceTrack {
            cfg,
            particles: storage(),
            scratch: storage(),
            rng: SplitMix64(seed),
            lost_avg: 0.0,
            level_norm: 0.0,
            level_active: false,
            travelled_m: 0.0,
            last_pose: None,
            recent: [Hop::default(); MAX_INIT_HOPS],
            recent_len: 0,
            recent_next: 0,
            estimate: None,
            stats: SourceTrackStats::default(),
        }
    }

    /// Takes new parameters and forgets the source (the next `init_hops`
    /// accepted hops initialise a new cloud); keeps the counters and the
    /// generator's state. Does not allocate: a particle count beyond the
    /// storage allocated at construction is refused, as is any invalid
    /// value, and then nothing changes.
    pub(crate) fn reconfigure(
        &mut self,
        config: &SourceTrackConfig,
    ) -> Result<(), SourceTrackError> {
        config.check()?;
        let capacity = self.particles.capacity().min(self.scratch.capacity());
        if config.particles > capacity {
            return Err(SourceTrackError::Count {
                key: "particles",
                value: config.particles,
                max: capacity,
            });
        }
        self.cfg = *config;
        self.particles.resize(config.particles, Particle::default());
        self.scratch.resize(config.particles, Particle::default());
        self.reset();
        Ok(())
    }

    #[cfg(test)]
    /// The configuration.
    pub(crate) fn config(&self) -> &SourceTrackConfig {
        &self.cfg
    }

    /// The estimate after the last accepted hop (None until the first
    /// `init_hops` hops have initialised the cloud). It
    /// is fixed in the odometry frame: between hops (sound blocked) read its
    /// bearing and range from the current pose with its helper functions.
    pub fn estimate(&self) -> Option<SourceEstimate> {
        self.estimate
    }

    /// The counters.
    pub fn stats(&self) -> SourceTrackStats {
        self.stats
    }

    /// The estimate seen from `pose` (None before the first estimate, or
    /// for a malformed pose). O(1), no allocation.
    pub(crate) fn view(&self, pose: &OdomPose) -> Option<SourceView> {
        let e = self.estimate?;
        if !pose_ok(pose) {
            return None;
        }
        let range_m = e.range_m(pose);
        let range_sigma_m = e.range_sigma_m(pose);
        Some(SourceView {
            x_m: e.x_m,
            y_m: e.y_m,
            cov_m2: e.cov_m2,
            range_m,
            range_sigma_m,
            bearing_rad: e.bearing_rad(pose),
            mode_probability: e.mode_probability,
            front_probability: e.front_probability,
            range_observable: e.range_rel_sigma(pose) < self.cfg.observable_rel_sigma,
            hops: self.stats.accepted,
            reinits: self.stats.reinits,
        })
    }

    #[cfg(test)]
    /// Probability that the source is in front of `pose` (None without an
    /// estimate, or for a malformed pose). O(particles), no allocation.
    pub(crate) fn front_probability(&self, pose: &OdomPose) -> Option<f64> {
        self.estimate?;
        if !pose_ok(pose) {
            return None;
        }
        let (s, c) = pose.heading_rad.sin_cos();
        let front: f64 = self
            .particles
            .iter()
            .filter(|p| c * (p.x_m - pose.x_m) + s * (p.y_m - pose.y_m) > 0.0)
            .map(Particle::output_weight)
            .sum();
        Some((front / self.output_mass()).clamp(0.0, 1.0))
    }

    /// Forgets the source and the remembered hops (the next `init_hops`
    /// accepted hops initialise); keeps the counters and the generator's
    /// state.
    pub(crate) fn reset(&mut self) {
        self.estimate = None;
        self.recent_len = 0;
        self.recent_next = 0;
    }

    /// Feeds one valid localizer hop. Does not allocate.
    pub fn update(&mut self, obs: &Observation) -> Outcome {
        let Some(hop) = self.validate_hop(obs) else {
            self.stats.rejected += 1;
            return Outcome::Rejected;
        };
        self.stats.accepted += 1;
        if let Some(last) = self.last_pose {
            let step = (hop.pose.x_m - last.x_m).hypot(hop.pose.y_m - last.y_m);
            self.travelled_m += step;
        }
        self.last_pose = Some(hop.pose);
        self.remember(hop);
        let outcome = if self.estimate.is_none() {
            if self.recent_len < self.cfg.init_hops {
                return Outcome::Collecting;
            }
            self.initialise(&self.median_recent());
            Outcome::Initialised
        } else {
            let predictive = self.reweight(&hop, true);
            let eps_u = 0.5 * self.cfg.outlier_fraction;
            // `predictive ≥ ε/2` whenever the weights are sane.
            let p_outlier = if predictive > 0.0 && predictive.is_finite() {
                (eps_u / predictive).min(1.0)
            } else {
                1.0
            };
            self.lost_avg += (p_outlier - self.lost_avg) / self.cfg.lost_memory_hops;
            let ess = self.normalise();
            if self.lost_avg > self.cfg.lost_outlier_fraction || ess.is_none() {
                self.stats.reinits += 1;
                self.initialise(&self.median_recent());
                Outcome::Reinitialised
            } else {
                let n = self.particles.len() as f64;
                if ess.is_some_and(|e| e < self.cfg.resample_ess_fraction * n) {
                    self.resample(&hop.pose);
                }
                Outcome::Updated
            }
        };
        self.estimate = Some(self.summarise(&hop.pose));
        outcome
    }

    fn validate_hop(&self, obs: &Observation) -> Option<Hop> {
        if !pose_ok(&obs.pose) || !obs.bearing_rad.is_finite() || !obs.coherence.is_finite() {
            return None;
        }
        let level = match obs.level_range_m {
            Some(r) if !(r.is_finite() && r > 0.0) => return None,
            Some(r) => self
                .cfg
                .level_log_sigma(obs.coherence.clamp(0.0, 1.0))
                .map(|sigma| (r.ln(), 1.0 / sigma)),
            None => None,
        };
        let z = obs.bearing_rad.sin();
        z.is_finite().then_some(Hop {
            pose: obs.pose,
            z,
            level,
        })
    }

    fn remember(&mut self, hop: Hop) {
        let k = self.cfg.init_hops;
        self.recent[self.recent_next] = hop;
        self.recent_next = (self.recent_next + 1) % k;
        self.recent_len = (self.recent_len + 1).min(k);
    }

    /// The remembered hop with the median `sin ψ` (the lower median for an
    /// even count). O(k²) for k ≤ [`MAX_INIT_HOPS`].
    fn median_recent(&self) -> Hop {
        let hops = &self.recent[..self.recent_len];
        let rank = (hops.len() - 1) / 2;
        // Ties broken by index, so exactly one hop has each rank.
        let below = |i: usize| {
            let zi = hops[i].z;
            hops.iter()
                .enumerate()
                .filter(|&(j, h)| h.z.total_cmp(&zi).then(j.cmp(&i)).is_lt())
                .count()
        };
        (0..hops.len())
            .find(|&i| below(i) == rank)
            .map_or(hops[0], |i| hops[i])
    }

    /// Step 2: both rays, stratified log-uniform ranges.
    fn initialise(&mut self, hop: &Hop) {
        let n = self.particles.len();
        let strata = n.div_ceil(2) as f64;
        let ln_min = self.cfg.range_min_m.ln();
        let ln_span = self.cfg.range_max_m.ln() - ln_min;
        let sigma = self.cfg.bearing_sigma;
        let w = 1.0 / n as f64;
        for (k, p) in self.particles.iter_mut().enumerate() {
            let mirror = k % 2 == 1;
            let u = ((k / 2) as f64 + self.rng.uniform()) / strata;
            let r = (ln_min + ln_span * u).exp();
            let psi = (hop.z + sigma * self.rng.normal()).clamp(-1.0, 1.0).asin();
            let theta = if mirror {
                std::f64::consts::PI - psi
            } else {
                psi
            };
            let (x_m, y_m) = hop.pose.to_odom(r * theta.cos(), r * theta.sin());
            *p = Particle {
                x_m,
                y_m,
                w,
                level_acc: 0.0,
                level_g: 1.0,
                level_out: 1.0,
            };
        }
        self.lost_avg = 0.0;
        self.level_norm = 0.0;
        self.level_active = false;
        self.travelled_m = 0.0;
        // The sampled rays already carry this hop's bearing: level only.
        self.reweight(hop, false);
        self.normalise();
    }

    /// Steps 3–4: multiplies the weights by the bearing likelihood (when
    /// `bearing`) and updates the level factors. Returns the predictive
    /// likelihood `Σ w_i ℓ_i` of the bearing (1 without it).
    fn reweight(&mut self, hop: &Hop, bearing: bool) -> f64 {
        let (s, c) = hop.pose.heading_rad.sin_cos();
        let (px, py) = (hop.pose.x_m, hop.pose.y_m);
        let sigma = self.cfg.bearing_sigma;
        let eps = self.cfg.outlier_fraction;
        let gauss = (1.0 - eps) / (sigma * (2.0 * std::f64::consts::PI).sqrt());
        let k = 0.5 / (sigma * sigma);
        let floor = 0.5 * eps;
        let beta = 1.0 / self.cfg.level_memory_hops;
        let d_new = (1.0 - beta) * self.level_norm + beta;
        self.level_norm = d_new;
        let inv_new = 1.0 / d_new;
        let level_work = self.level_active || hop.level.is_some();
        self.level_active = hop.level.is_some() || self.level_active;
        let (ln_lvl, inv_sigma) = hop.level.unwrap_or((0.0, 0.0));
        let has_level = hop.level.is_some();
        let z = hop.z;
        let mut predictive = 0.0;
        for p in &mut self.particles {
            let (dx, dy) = (p.x_m - px, p.y_m - py);
            let r2 = (dx * dx + dy * dy).max(MIN_RANGE2_M2);
            let mut w = p.w;
            if bearing {
                let yr = -s * dx + c * dy;
                let e = z - yr / r2.sqrt();
                let l = gauss * exp32(-k * e * e) + floor;
                predictive += w * l;
                w *= l;
            }
            if level_work {
                let lambda = if has_level {
                    let e = (ln_lvl - 0.5 * ln32(r2)) * inv_sigma;
                    (-0.5 * e * e).max(LEVEL_LOG_FLOOR)
                } else {
                    0.0
                };
                let acc = (1.0 - beta) * p.level_acc + beta * lambda;
                let f = exp32(acc * inv_new);
                let g = f.max(LEVEL_PROPOSAL_MIN);
                w *= g / p.level_g;
                p.level_g = g;
                // F/G without a second division.
                p.level_out = (f * (1.0 / LEVEL_PROPOSAL_MIN)).min(1.0);
                p.level_acc = acc;
            }
            p.w = w;
        }
        if bearing { predictive } else { 1.0 }
    }

    /// Normalises the weights; returns the effective sample size, or None if
    /// the weights are degenerate (then the caller re-initialises).
    fn normalise(&mut self) -> Option<f64> {
        let sum: f64 = self.particles.iter().map(|p| p.w).sum();
        if !(sum > 0.0 && sum.is_finite()) {
            return None;
        }
        let inv = 1.0 / sum;
        let mut sq = 0.0;
        for p in &mut self.particles {
            p.w *= inv;
            sq += p.w * p.w;
        }
        Some(1.0 / sq)
    }

    /// Step 6: systematic resampling and Liu–West regularisation per side
    /// of `pose`.
    fn resample(&mut self, pose: &OdomPose) {
        self.stats.resamples += 1;
        let n = self.particles.len();
        let (s, c) = pose.heading_rad.sin_cos();
        let mut m = [Moments::default(); 2];
        for p in &self.particles {
            let (dx, dy) = (p.x_m - pose.x_m, p.y_m - pose.y_m);
            m[side(s, c, dx, dy)].add(p.w, dx, dy);
        }
        let h = self.cfg.roughen_bandwidth;
        let a = (1.0 - h * h).sqrt();
        let drift = self.cfg.drift_per_m * self.travelled_m;
        let f2 = self.cfg.roughen_floor_m * self.cfg.roughen_floor_m + drift * drift;
        self.travelled_m = 0.0;
        // Per side: the shrink target (1 − a)·μ (odometry frame) and the
        // jitter's Cholesky factor.
        let mut kernel = [((0.0, 0.0), [0.0; 3]); 2];
        for (k, mo) in kernel.iter_mut().zip(&m) {
            let ((mx, my), cov) = mo.mean_cov().unwrap_or(((0.0, 0.0), [[0.0; 2]; 2]));
            let c00 = h * h * cov[0][0] + f2;
            let c01 = h * h * cov[0][1];
            let c11 = h * h * cov[1][1] + f2;
            let l00 = c00.sqrt();
            let l10 = c01 / l00;
            let l11 = (c11 - l10 * l10).max(0.0).sqrt();
            let target = ((1.0 - a) * (mx + pose.x_m), (1.0 - a) * (my + pose.y_m));
            *k = (target, [l00, l10, l11]);
        }
        let step = 1.0 / n as f64;
        let mut u = self.rng.uniform() * step;
        let mut j = 0;
        let mut cum = self.particles[0].w;
        for k in 0..n {
            while u > cum && j + 1 < n {
                j += 1;
                cum += self.particles[j].w;
            }
            let mut p = self.particles[j];
            let ((tx, ty), l) = kernel[side(s, c, p.x_m - pose.x_m, p.y_m - pose.y_m)];
            let (n1, n2) = (self.rng.normal(), self.rng.normal());
            p.x_m = a * p.x_m + tx + l[0] * n1;
            p.y_m = a * p.y_m + ty + l[1] * n1 + l[2] * n2;
            p.w = step;
            self.scratch[k] = p;
            u += step;
        }
        std::mem::swap(&mut self.particles, &mut self.scratch);
    }

    /// `Σ w_i F_i/G_i`: positive, because the weights sum to 1 and
    /// `F_i/G_i ≥ e^−6`.
    #[cfg(test)]
    fn output_mass(&self) -> f64 {
        self.particles.iter().map(Particle::output_weight).sum()
    }

    /// The output at `pose`, weighted by bearings and level (`w_i F_i/G_i`,
    /// `w_i` carrying `G_i`).
    fn summarise(&self, pose: &OdomPose) -> SourceEstimate {
        let (s, c) = pose.heading_rad.sin_cos();
        // Unnormalised moments: means and covariances do not need the total.
        let mut m = [Moments::default(); 2];
        for p in &self.particles {
            let (dx, dy) = (p.x_m - pose.x_m, p.y_m - pose.y_m);
            m[side(s, c, dx, dy)].add(p.output_weight(), dx, dy);
        }
        let inv = 1.0 / (m[0].w + m[1].w);
        let front = m[0].w * inv;
        let dom = usize::from(m[1].w > m[0].w);
        let ((mx, my), cov) = m[dom]
            .mean_cov()
            .expect("the dominant side has at least half of a positive mass");
        // The other side's particles inside the dominant side's 3σ ellipse
        // belong to the same cluster: one straddling the lateral axis (the
        // source abeam), where front and back agree.
        let mut joined = m[dom];
        let det = cov[0][0] * cov[1][1] - cov[0][1] * cov[0][1];
        if m[1 - dom].w > 1e-9 * m[dom].w && det > 1e-18 {
            let (i00, i01, i11) = (cov[1][1] / det, -cov[0][1] / det, cov[0][0] / det);
            for p in &self.particles {
                let (dx, dy) = (p.x_m - pose.x_m, p.y_m - pose.y_m);
                if side(s, c, dx, dy) == dom {
                    continue;
                }
                let (ex, ey) = (dx - mx, dy - my);
                if ex * ex * i00 + 2.0 * ex * ey * i01 + ey * ey * i11 < 9.0 {
                    joined.add(p.output_weight(), dx, dy);
                }
            }
        }
        let ((mx, my), cov) = joined.mean_cov().unwrap_or(((mx, my), cov));
        let mut e = SourceEstimate {
            x_m: pose.x_m + mx,
            y_m: pose.y_m + my,
            cov_m2: cov,
            mode_probability: (joined.w * inv).clamp(0.0, 1.0),
            front_probability: front.clamp(0.0, 1.0),
            range_observable: false,
            pose: *pose,
        };
        e.range_observable = e.range_rel_sigma(pose) < self.cfg.observable_rel_sigma;
        e
    }
}

/// `exp` in single precision: plenty for a likelihood, and about twice as
/// fast as `f64::exp` (the update's budget is the two `exp` and one `ln`
/// per particle). Arguments below −87 underflow to 0 as f32 (callers add
/// a floor).
fn exp32(x: f64) -> f64 {
    f64::from((x as f32).exp())
}

/// `ln` in single precision, for `x` in the f32 normal range (a squared
/// range, clamped by the caller to ≥ 1e-12 and below (2·MAX_POSE_M)²·2).
fn ln32(x: f64) -> f64 {
    f64::from((x as f32).ln())
}

/// 0 for a robot-frame offset in front (`x_r > 0`), 1 behind.
fn side(s: f64, c: f64, dx: f64, dy: f64) -> usize {
    usize::from(c * dx + s * dy <= 0.0)
}

fn pose_ok(p: &OdomPose) -> bool {
    p.x_m.is_finite()
        && p.y_m.is_finite()
        && p.heading_rad.is_finite()
        && p.x_m.abs() <= MAX_POSE_M
        && p.y_m.abs() <= MAX_POSE_M
}

#[cfg(test)]
mod tests;
