//! A memo of the governor's ring walk over the occupied bits, so that a
//! control tick that sees the same bits from the same cell as the tick
//! before does not walk them again.
//!
//! Purpose: the occupied cells in the Chebyshev rings round the robot's
//! cell change only when an occupied bit flips, the window scrolls, or the
//! robot enters another cell. At 200 Hz and 0.4 m/s the robot crosses a
//! 4 cm cell every ~20 ticks, and a wall that has been seen stops flipping
//! bits once its cells saturate, so most ticks would gather the same rows
//! and find the same cells again.
//!
//! Algorithm ([`RingCache::walk`]): the key is the grid's epoch (bumped on
//! every bit change and window move, [`OccupancyGrid::epoch`]), the centre
//! cell and the ring count. On a miss, walk the bits in full
//! ([`super::rings::occupied_rings`]) and store each occupied cell, in
//! the walk's order; more than [`CAPACITY`] cells mark the key
//! as overflowed, and the caller then walks the bits directly. Each cell
//! is stored as its [`CellSite`] (centre, corner, storage index), so a hit
//! of the memo reads no coordinates and computes no index. On a hit, hand
//! back the stored sites. The caller reads each cell's point (its hit
//! box) from the grid through the site as it goes, so a hit that only
//! widens the box of a cell that stays occupied need not change the key.
//!
//! Invariants: the stored sequence is exactly the walk's, cell for cell; a
//! key is never stale, because every change of the bits and every move of
//! the window (which moves the storage indices) changes the epoch; the
//! store is allocated at construction, nothing allocates afterwards.

use super::grid::{CellSite, OccupancyGrid};
use super::rings::occupied_rings;

/// Occupied cells the memo holds at most (40 KiB of sites). The shipped
/// 1 m reach of 4 cm cells spans 53 × 53 cells; a wall seen across it
/// fills under a hundred, two walls of a corner about twice that.
pub(super) const CAPACITY: usize = 1024;

/// The memo. See the module documentation.
#[derive(Debug, Clone)]
pub(super) struct RingCache {
    /// (grid epoch, centre cell, rings) of the stored walk.
    key: Option<(u64, (i64, i64), i64)>,
    /// The walk had more than [`CAPACITY`] cells.
    overflow: bool,
    n: usize,
    sites: Box<[CellSite]>,
}

impl Default for RingCache {
    fn default() -> Self {
        RingCache {
            key: None,
            overflow: false,
            n: 0,
            sites: vec![CellSite::default(); CAPACITY].into_boxed_slice(),
        }
    }
}

impl RingCache {
    /// The sites of the occupied cells of rings `1..=rings` round
    /// `centre`, in [`occupied_rings`]' order; `None` when there are more
    /// than [`CAPACITY`] (walk the bits instead).
    pub(super) fn walk(
        &mut self,
        g: &OccupancyGrid,
        centre: (i64, i64),
        rings: i64,
    ) -> Option<&[CellSite]> {
        let key = (g.epoch(), centre, rings);
        if self.key != Some(key) {
            let (mut n, mut overflow) = (0, false);
            let store = &mut self.sites;
            occupied_rings(g, centre, rings, &mut |c| {
                if n == store.len() {
                    overflow = true;
                    return false;
                }
                store[n] = g.site(c);
                n += 1;
                true
            });
            self.key = Some(key);
            self.n = n;
            self.overflow = overflow;
        }
        (!self.overflow).then(|| &self.sites[..self.n])
    }
}
