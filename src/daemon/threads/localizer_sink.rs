//! The audio thread's consumer: every captured block goes to the recorder's
//! audio tap and to the localizer, whose estimates are published for the
//! control thread.
//!
//! Invariants: nothing here allocates or locks per block; a retuned
//! localizer (from `tune`) takes over only at a block boundary, reset, so
//! no hop mixes two configurations; a gap in the capture resets the
//! localizer, so no hop spans it.

use crate::clock::Time;
use crate::daemon::threads::audio::{AudioBlock, BlockSink};
use crate::localize::{Estimate, Localizer};
use crate::record::AudioTap;
use crate::record::tap::AudioFormat;
use crate::rt::{latest, mailbox};

/// Feeds audio blocks to the localizer and publishes its estimates.
pub(crate) struct LocalizerSink {
    /// The localizer in force.
    pub(crate) localizer: Localizer,
    /// Where a retuned localizer arrives.
    pub(crate) swap: mailbox::Taker<Localizer>,
    /// The latest estimate, for the control thread.
    pub(crate) out: latest::Writer<Option<Estimate>>,
    /// The recorder's audio tap.
    pub(crate) tap: AudioTap,
}

impl BlockSink for LocalizerSink {
    fn block(&mut self, block: AudioBlock<'_>, t_first: Time) {
        if self.swap.take_into(&mut self.localizer) {
            self.localizer.reset();
        }
        let n = match block {
            AudioBlock::I16(s) => s.len(),
            AudioBlock::I32(s) => s.len(),
            AudioBlock::F32(s) => s.len(),
        };
        match block {
            AudioBlock::I16(s) => {
                let w = s.iter().map(|&x| i32::from(x));
                self.tap.block(t_first, AudioFormat::I16, n, w);
            }
            AudioBlock::I32(s) => self
                .tap
                .block(t_first, AudioFormat::I32, n, s.iter().copied()),
            AudioBlock::F32(s) => {
                let w = s.iter().map(|x| x.to_bits() as i32);
                self.tap.block(t_first, AudioFormat::F32, n, w);
            }
        }
        let out = &mut self.out;
        let mut publish = |e: &Estimate| out.publish(Some(*e));
        match block {
            AudioBlock::I16(s) => self.localizer.push_i16(s, t_first, &mut publish),
            AudioBlock::I32(s) => self.localizer.push_i32(s, t_first, &mut publish),
            AudioBlock::F32(s) => self.localizer.push_f32(s, t_first, &mut publish),
        }
    }

    fn gap(&mut self) {
        self.tap.gap();
        self.localizer.reset();
    }
}
