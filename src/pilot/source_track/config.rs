//! The source estimator's configuration and its validation (see the
//! parent module for what each parameter does in the algorithm).

use serde::{Deserialize, Serialize};

/// Largest particle count [`SourceTrackConfig::check`] accepts.
pub const MAX_PARTICLES: usize = 4096;

/// Longest initialisation window [`SourceTrackConfig::check`] accepts.
pub const MAX_INIT_HOPS: usize = 15;

/// `[pilot.source_track]`: the bearing-only source estimator, an observer
/// whose position, range and covariance the status, `subscribe`, the
/// recordings and the plots report beside eq. 8's distance. It does not
/// steer the robot. Live-tunable: a change forgets the source and starts
/// a new cloud (the particle storage is allocated for [`MAX_PARTICLES`]
/// at start, so no change allocates).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SourceTrackConfig {
    /// Switch (on by default; off, nothing is estimated or reported).
    pub enabled: bool,
    /// Number of particles, 1..=[`MAX_PARTICLES`].
    pub particles: usize,
    /// Hops collected before the first estimate (and looked back on at a
    /// re-initialisation): the cloud starts from the one with the median
    /// `sin ψ`, so a reflection on the first hop cannot seed it;
    /// 1..=[`MAX_INIT_HOPS`].
    pub init_hops: usize,
    /// Nearest source distance at initialisation, m.
    pub range_min_m: f64,
    /// Farthest source distance at initialisation, m, ≤ 1000.
    pub range_max_m: f64,
    /// Standard deviation of the measured `sin ψ` (dimensionless; 0.035 is
    /// 2° at ψ = 0), in [0.0001, 2].
    pub bearing_sigma: f64,
    /// Share ε of outlier bearings (reflections), in (0, 1).
    pub outlier_fraction: f64,
    /// σ of the log level range at coherence 1 (σ_min), in [0.001, 100].
    pub level_sigma_min: f64,
    /// Coherence at and below which the level range is ignored (γ_off),
    /// in [0, 1).
    pub level_coherence_off: f64,
    /// Memory of the level term's exponential average, hops (≥ 1).
    pub level_memory_hops: f64,
    /// Regularisation bandwidth h after resampling, in [0, 1).
    pub roughen_bandwidth: f64,
    /// Numerical floor of the regularisation jitter after resampling, m,
    /// in (0, 1]: keeps particles distinct while the robot stands still.
    pub roughen_floor_m: f64,
    /// The odometry's drift, m per m driven, in [0, 1]: the static
    /// source's only process noise, `drift_per_m` times the path driven
    /// since the last resample (a differential-drive robot's wheel
    /// odometry drifts by a few per cent of the distance; 0.02 is such a
    /// figure, not tuned on any benchmark).
    pub drift_per_m: f64,
    /// Resample when the effective sample size is below this share of the
    /// particles, in (0, 1].
    pub resample_ess_fraction: f64,
    /// Re-initialise when the average outlier probability of the hops
    /// exceeds this, in (0, 1].
    pub lost_outlier_fraction: f64,
    /// Memory of that average, hops (≥ 1).
    pub lost_memory_hops: f64,
    /// The range counts as observable when its σ is below this share of
    /// the range (> 0).
    pub observable_rel_sigma: f64,
}

impl Default for SourceTrackConfig {
    fn default() -> Self {
        SourceTrackConfig {
            enabled: true,
            particles: 384,
            init_hops: 5,
            range_min_m: 0.2,
            range_max_m: 8.0,
            bearing_sigma: 0.035,
            outlier_fraction: 0.1,
            level_sigma_min: 0.15,
            level_coherence_off: 0.2,
            level_memory_hops: 5.0,
            roughen_bandwidth: 0.2,
            roughen_floor_m: 0.0001,
            drift_per_m: 0.02,
            resample_ess_fraction: 0.5,
            lost_outlier_fraction: 0.5,
            lost_memory_hops: 20.0,
            observable_rel_sigma: 0.25,
        }
    }
}

/// Why a [`SourceTrackConfig`] is invalid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SourceTrackError {
    /// A count (`particles`, `init_hops`) is 0 or above its maximum.
    #[error("source_track.{key} must be in 1..={max}, got {value}")]
    Count {
        /// The key.
        key: &'static str,
        /// The value given.
        value: usize,
        /// [`MAX_PARTICLES`] or [`MAX_INIT_HOPS`].
        max: usize,
    },
    /// A number is non-finite or out of its range.
    #[error("source_track.{key} must be {expected}, got {value}")]
    Invalid {
        /// The key.
        key: &'static str,
        /// The value given.
        value: f64,
        /// Its valid range.
        expected: &'static str,
    },
    /// `range_min_m` is not below `range_max_m`.
    #[error("source_track.range_min_m ({min}) must be less than source_track.range_max_m ({max})")]
    RangeOrder {
        /// `range_min_m`.
        min: f64,
        /// `range_max_m`.
        max: f64,
    },
}

fn check(
    key: &'static str,
    value: f64,
    ok: bool,
    expected: &'static str,
) -> Result<(), SourceTrackError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(SourceTrackError::Invalid {
            key,
            value,
            expected,
        })
    }
}

impl SourceTrackConfig {
    /// Checks every value; the first invalid one is returned.
    pub(crate) fn check(&self) -> Result<(), SourceTrackError> {
        for (key, value, max) in [
            ("particles", self.particles, MAX_PARTICLES),
            ("init_hops", self.init_hops, MAX_INIT_HOPS),
        ] {
            if value == 0 || value > max {
                return Err(SourceTrackError::Count { key, value, max });
            }
        }
        let c = self;
        check("range_min_m", c.range_min_m, c.range_min_m > 0.0, "> 0")?;
        let r = c.range_max_m;
        check("range_max_m", r, r > 0.0 && r <= 1000.0, "in (0, 1000]")?;
        if c.range_min_m >= c.range_max_m {
            return Err(SourceTrackError::RangeOrder {
                min: c.range_min_m,
                max: c.range_max_m,
            });
        }
        let b = c.bearing_sigma;
        check(
            "bearing_sigma",
            b,
            (1e-4..=2.0).contains(&b),
            "in [0.0001, 2]",
        )?;
        let e = c.outlier_fraction;
        check("outlier_fraction", e, e > 0.0 && e < 1.0, "in (0, 1)")?;
        let s = c.level_sigma_min;
        check(
            "level_sigma_min",
            s,
            (1e-3..=100.0).contains(&s),
            "in [0.001, 100]",
        )?;
        let g = c.level_coherence_off;
        check(
            "level_coherence_off",
            g,
            (0.0..1.0).contains(&g),
            "in [0, 1)",
        )?;
        let m = c.level_memory_hops;
        check("level_memory_hops", m, m >= 1.0, ">= 1")?;
        let h = c.roughen_bandwidth;
        check("roughen_bandwidth", h, (0.0..1.0).contains(&h), "in [0, 1)")?;
        let f = c.roughen_floor_m;
        check("roughen_floor_m", f, f > 0.0 && f <= 1.0, "in (0, 1]")?;
        let d = c.drift_per_m;
        check("drift_per_m", d, (0.0..=1.0).contains(&d), "in [0, 1]")?;
        let r = c.resample_ess_fraction;
        check("resample_ess_fraction", r, r > 0.0 && r <= 1.0, "in (0, 1]")?;
        let l = c.lost_outlier_fraction;
        check("lost_outlier_fraction", l, l > 0.0 && l <= 1.0, "in (0, 1]")?;
        let m = c.lost_memory_hops;
        check("lost_memory_hops", m, m >= 1.0, ">= 1")?;
        let o = c.observable_rel_sigma;
        check("observable_rel_sigma", o, o > 0.0, "> 0")?;
        Ok(())
    }

    /// σ of the log level range at `coherence` (step 5 of the header), or
    /// `None` where the level is uninformative (γ ≤ γ_off, or γ not finite).
    /// γ above 1 counts as 1.
    pub(crate) fn level_log_sigma(&self, coherence: f64) -> Option<f64> {
        let off = self.level_coherence_off;
        if !coherence.is_finite() || coherence <= off {
            return None;
        }
        let g = coherence.min(1.0);
        Some(self.level_sigma_min * (1.0 - off) / (g - off))
    }
}

impl SourceTrackError {
    /// The key at fault, within `[pilot.source_track]`.
    fn key(&self) -> &'static str {
        match self {
            SourceTrackError::Count { key, .. } | SourceTrackError::Invalid { key, .. } => key,
            SourceTrackError::RangeOrder { .. } => "range_min_m",
        }
    }

    /// What the key must be, without the key.
    fn requirement(&self) -> String {
        match self {
            SourceTrackError::Count { value, max, .. } => {
                format!("must be in 1..={max}, got {value}")
            }
            SourceTrackError::Invalid {
                value, expected, ..
            } => format!("must be {expected}, got {value}"),
            SourceTrackError::RangeOrder { min, max } => {
                format!("({min}) must be less than range_max_m ({max})")
            }
        }
    }
}

/// The config file's form of [`SourceTrackConfig::check`]: the first
/// invalid key, named under the caller's section.
impl crate::config::Validate for SourceTrackConfig {
    fn validate(&self, v: &mut crate::config::Validator) {
        if let Err(e) = self.check() {
            v.error(e.key(), e.requirement());
        }
    }
}
