//! Optional exponential smoothing of the bearing and the level.
//!
//! Algorithm: a first-order low-pass with time constant `τ` updated at
//! irregular instants: `y += (1 − exp(−Δt/τ))·(x − y)`, where `Δt` is the
//! time since the previous update. After a gap (say a silence between bursts)
//! the filter therefore follows the first new value almost completely instead
//! of clinging to stale ones. Latency: for a step, 63 % after `τ`; for a ramp
//! of slope `a`, a steady lag of `a·τ`. `τ = 0` passes values through.
//!
//! Invariants: the output is always a convex combination of inputs, so it
//! stays finite for finite inputs; non-finite inputs are ignored.

use crate::clock::Time;

/// A first-order exponential filter over irregularly timed samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Ema {
    tau_s: f64,
    state: Option<(Time, f64)>,
}

impl Ema {
    /// A filter with time constant `tau_s` (≤ 0 or NaN: pass-through).
    pub(crate) fn new(tau_s: f64) -> Self {
        Ema {
            tau_s: if tau_s > 0.0 { tau_s } else { 0.0 },
            state: None,
        }
    }

    /// Feeds `x` observed at `t`; returns the filtered value.
    pub(crate) fn update(&mut self, t: Time, x: f64) -> f64 {
        if !x.is_finite() {
            return self.state.map_or(0.0, |s| s.1);
        }
        let y = match self.state {
            Some((t0, y0)) if self.tau_s > 0.0 => {
                let dt = t.secs_since(t0).max(0.0);
                y0 + (1.0 - (-dt / self.tau_s).exp()) * (x - y0)
            }
            _ => x,
        };
        self.state = Some((t, y));
        y
    }

    /// Forgets the history.
    pub(crate) fn reset(&mut self) {
        self.state = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_response_reaches_63_percent_after_tau() {
        let mut f = Ema::new(0.1);
        f.update(Time::ZERO, 0.0);
        let mut y = 0.0;
        for i in 1..=100 {
            y = f.update(Time::from_nanos(i * 1_000_000), 1.0);
        }
        assert!((y - (1.0 - (-1.0f64).exp())).abs() < 1e-9, "{y}");
    }

    #[test]
    fn zero_tau_passes_through_and_nan_is_ignored() {
        let mut f = Ema::new(0.0);
        assert_eq!(f.update(Time::ZERO, 3.0), 3.0);
        assert_eq!(f.update(Time::from_nanos(1), -1.0), -1.0);
        assert_eq!(f.update(Time::from_nanos(2), f64::NAN), -1.0);
        let mut g = Ema::new(1.0);
        g.update(Time::ZERO, 1.0);
        // A long gap: the new value dominates.
        let y = g.update(Time::from_nanos(10_000_000_000), 5.0);
        assert!((y - 5.0).abs() < 1e-3);
    }
}
