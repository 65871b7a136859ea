//! Alive-counter supervision: is this frame new, a repeat, or did frames go
//! missing?
//!
//! Every `phonotaxis` frame carries an 8-bit counter that its sender advances
//! by one per frame (wrapping). A receiver keeps one [`AliveMonitor`] per
//! sender. Rules (docs/can-protocol.md): a driver drops a setpoint whose
//! counter equals the previous one (a replayed or stuck frame, e.g. an old
//! frame left in a TX queue) and counts gaps; after its watchdog fires it
//! forgets the counter ([`AliveMonitor::reset`]) and accepts any value again.

/// What one counter value means relative to the previous.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AliveStatus {
    /// The first value since construction or reset.
    First,
    /// Exactly one more than the previous.
    InSequence,
    /// `lost` frames are missing in between (1–254).
    Skipped {
        /// Frames missing.
        lost: u8,
    },
    /// The same value again: stale or replayed; drop the frame.
    Repeated,
}

/// Tracks one sender's alive counter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct AliveMonitor {
    last: Option<u8>,
}

impl AliveMonitor {
    /// A monitor that has seen nothing.
    pub const fn new() -> Self {
        AliveMonitor { last: None }
    }

    /// Classifies `counter` and remembers it (a repeat changes nothing).
    pub fn observe(&mut self, counter: u8) -> AliveStatus {
        let status = match self.last {
            None => AliveStatus::First,
            Some(prev) => match counter.wrapping_sub(prev) {
                0 => AliveStatus::Repeated,
                1 => AliveStatus::InSequence,
                d => AliveStatus::Skipped { lost: d - 1 },
            },
        };
        self.last = Some(counter);
        status
    }

    /// Forgets the previous value.
    pub(crate) fn reset(&mut self) {
        self.last = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sequence_repeat_skip_and_wrap() {
        let mut m = AliveMonitor::new();
        assert_eq!(m.observe(254), AliveStatus::First);
        assert_eq!(m.observe(255), AliveStatus::InSequence);
        assert_eq!(m.observe(0), AliveStatus::InSequence);
        assert_eq!(m.observe(0), AliveStatus::Repeated);
        assert_eq!(m.observe(3), AliveStatus::Skipped { lost: 2 });
        assert_eq!(m.observe(2), AliveStatus::Skipped { lost: 254 });
        m.reset();
        assert_eq!(m.observe(2), AliveStatus::First);
    }
}
