//! The sound estimate the control core steers by: the newest hop, unless it
//! was gated for its direction only, when the newest valid one stands.
//!
//! Purpose: the localizer gates a hop whose direction is unreliable (its
//! interaural coherence below the chance level, or its correlation peak on
//! the edge of the lags), and in a live room most hops can be gated while
//! the valid ones between them are right: in the simulator's reverberant
//! rooms at about 2 m, 60–70 % of the hops. Handing the controller the
//! newest hop made the sound "not fresh" on most ticks; its weight faded
//! (`controller::fade`) and the robot crawled until the run timed out.
//!
//! Algorithm, per tick, for the newest hop `e`:
//! - `e` valid: it is kept, and handed on;
//! - `e` invalid for its direction (`Incoherent`, `NoPeak`): the kept hop
//!   is handed on, with its own timestamp, so its age keeps growing and the
//!   controller's `sound_max_age_s` ends it as it ends any old estimate;
//!   without a kept hop, `e` is handed on;
//! - `e` invalid because the sound is gone or corrupt (`Silent`, `Faded`,
//!   `NonFinite`): `e` is handed on and the kept hop forgotten, so a stop of
//!   the sound fades the drive at once, as before.
//!
//! [`SoundHold::new_hop`] tells the one valid hop apart from its repeats:
//! the hop the pilot hears again on later ticks (its own, or held) has the
//! timestamp it had, so a valid hop whose timestamp differs from the last
//! one seen is new. The source estimator takes each hop once.
//!
//! Invariants: no allocation; `Copy`; the status still reports the newest
//! hop, this only chooses what the pilot hears.

use crate::localize::{Estimate, InvalidReason};

/// The newest valid hop, kept across hops gated for their direction.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct SoundHold {
    kept: Option<Estimate>,
    /// The timestamp of the last hop [`Self::new_hop`] called new.
    last_new: Option<crate::clock::Time>,
}

impl SoundHold {
    /// The estimate the pilot hears this tick, for the newest hop `newest`.
    pub(crate) fn select(&mut self, newest: Option<&Estimate>) -> Option<Estimate> {
        let e = *newest?;
        match e.invalid_reason {
            None if e.valid => {
                self.kept = Some(e);
                Some(e)
            }
            Some(InvalidReason::Incoherent | InvalidReason::NoPeak) => self.kept.or(Some(e)),
            _ => {
                self.kept = None;
                Some(e)
            }
        }
    }

    /// The interaural coherence of `heard` (what [`Self::select`] chose
    /// this tick) if it is a valid hop not called new before; `None` for
    /// no sound, an invalid hop or a repeat.
    pub(crate) fn new_hop(&mut self, heard: Option<&Estimate>) -> Option<f64> {
        let e = heard.filter(|e| e.valid && Some(e.t) != self.last_new)?;
        self.last_new = Some(e.t);
        Some(e.coherence)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::Time;

    fn hop(t_ms: u64, bearing_rad: f64, reason: Option<InvalidReason>) -> Estimate {
        Estimate {
            t: Time::from_nanos(t_ms * 1_000_000),
            itd_s: 0.0,
            bearing_rad,
            level_db: -30.0,
            distance_m: Some(1.0),
            confidence: 0.5,
            coherence: 0.5,
            direct_fraction: 1.0,
            valid: reason.is_none(),
            invalid_reason: reason,
        }
    }

    #[test]
    fn a_hop_gated_for_its_direction_keeps_the_last_valid_one_with_its_age() {
        let mut h = SoundHold::default();
        let good = hop(10, 0.3, None);
        assert_eq!(h.select(Some(&good)), Some(good));
        for reason in [InvalidReason::Incoherent, InvalidReason::NoPeak] {
            let bad = hop(20, -1.2, Some(reason));
            // The kept hop, with its own (older) timestamp.
            assert_eq!(h.select(Some(&bad)), Some(good), "{reason:?}");
        }
        let newer = hop(30, 0.2, None);
        assert_eq!(h.select(Some(&newer)), Some(newer));
    }

    #[test]
    fn a_stopped_or_corrupt_sound_is_handed_on_and_forgets_the_kept_hop() {
        for reason in [
            InvalidReason::Silent,
            InvalidReason::Faded,
            InvalidReason::NonFinite,
        ] {
            let mut h = SoundHold::default();
            h.select(Some(&hop(10, 0.3, None)));
            let gone = hop(20, f64::NAN, Some(reason));
            let got = h.select(Some(&gone)).expect("handed on");
            assert!(!got.valid && got.invalid_reason == Some(reason));
            // Nothing kept any more: a later gated hop is handed on as is.
            let gated = hop(30, 0.1, Some(InvalidReason::Incoherent));
            assert_eq!(h.select(Some(&gated)), Some(gated), "{reason:?}");
        }
    }

    #[test]
    fn no_hop_and_no_kept_hop_give_what_came() {
        let mut h = SoundHold::default();
        assert_eq!(h.select(None), None);
        let gated = hop(5, 0.1, Some(InvalidReason::Incoherent));
        assert_eq!(h.select(Some(&gated)), Some(gated));
    }

    #[test]
    fn a_valid_hop_is_new_once_and_a_held_or_gated_one_never() {
        let mut h = SoundHold::default();
        let good = hop(10, 0.3, None);
        let heard = h.select(Some(&good));
        assert_eq!(h.new_hop(heard.as_ref()), Some(0.5));
        // The same hop on the next tick.
        let heard = h.select(Some(&good));
        assert_eq!(h.new_hop(heard.as_ref()), None);
        // Gated: the kept one is heard again, not new.
        let heard = h.select(Some(&hop(20, -1.0, Some(InvalidReason::Incoherent))));
        assert_eq!(heard, Some(good));
        assert_eq!(h.new_hop(heard.as_ref()), None);
        // Gone: an invalid hop is never new.
        let heard = h.select(Some(&hop(30, 0.0, Some(InvalidReason::Silent))));
        assert_eq!(h.new_hop(heard.as_ref()), None);
        assert_eq!(h.new_hop(None), None);
        // The next valid hop is.
        let next = hop(40, 0.2, None);
        let heard = h.select(Some(&next));
        assert_eq!(h.new_hop(heard.as_ref()), Some(0.5));
    }
}
