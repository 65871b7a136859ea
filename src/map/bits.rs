//! Which cells of the grid are occupied, as bits, so the governor's query
//! finds them without reading every cell (its per-tick cost).
//!
//! Layout: one [`LineBits`] per axis. `by_x` has a line per storage column
//! (`ix mod N`) holding a bit per storage row (`iy mod N`); `by_y` is its
//! transpose. Each line stores its [`GRID_CELLS`] bits twice in a row, so
//! a window of up to 64 cells starting at any storage position is one
//! contiguous bit range: no wrap-around case when reading.
//!
//! Invariants: the bits equal `logodds ≥ OCCUPIED_LOGODDS` of every stored
//! cell after every mutation of the grid (the grid keeps them so:
//! [`super::grid::OccupancyGrid`]); allocated at construction
//! (2 × [`GRID_CELLS`] × [`WORDS`] × 8 B = 12 800 B), nothing afterwards.

use super::grid::GRID_CELLS;

/// Words per line: the line's bits twice.
pub(super) const WORDS: usize = (2 * GRID_CELLS).div_ceil(64);

/// [`GRID_CELLS`] lines of [`GRID_CELLS`] bits each, every line doubled.
#[derive(Debug, Clone)]
pub(super) struct LineBits {
    lines: Box<[[u64; WORDS]]>,
}

impl LineBits {
    /// Bytes on the heap.
    #[cfg(test)]
    pub(super) const HEAP_BYTES: usize = GRID_CELLS * WORDS * 8;

    /// All clear.
    pub(super) fn new() -> LineBits {
        LineBits {
            lines: vec![[0; WORDS]; GRID_CELLS].into_boxed_slice(),
        }
    }

    /// Clears every bit.
    pub(super) fn clear(&mut self) {
        self.lines.fill([0; WORDS]);
    }

    /// Sets bit `pos` of `line` to `on` (both copies).
    pub(super) fn set(&mut self, line: usize, pos: usize, on: bool) {
        let l = &mut self.lines[line];
        for p in [pos, pos + GRID_CELLS] {
            let (w, b) = (p / 64, p % 64);
            if on {
                l[w] |= 1 << b;
            } else {
                l[w] &= !(1 << b);
            }
        }
    }

    /// Clears `line`.
    pub(super) fn clear_line(&mut self, line: usize) {
        self.lines[line] = [0; WORDS];
    }

    /// Clears bit `pos` of every line.
    pub(super) fn clear_pos(&mut self, pos: usize) {
        for line in 0..GRID_CELLS {
            self.set(line, pos, false);
        }
    }

    /// Bits `start .. start + len` of `line` (`start < GRID_CELLS`,
    /// `len ≤ 64`), bit `t` of the result being position
    /// `(start + t) mod GRID_CELLS`.
    #[inline]
    pub(super) fn window(&self, line: usize, start: usize, len: usize) -> u64 {
        debug_assert!(start < GRID_CELLS && len <= 64);
        let l = &self.lines[line];
        let (w, b) = (start / 64, start % 64);
        let mut v = l[w] >> b;
        if b > 0 {
            v |= l[w + 1] << (64 - b);
        }
        if len < 64 { v & ((1 << len) - 1) } else { v }
    }

    /// The words of `line` (a copy, for [`ones`]).
    pub(super) fn line(&self, line: usize) -> [u64; WORDS] {
        self.lines[line]
    }
}

/// The set positions `< GRID_CELLS` of a line's words, ascending.
pub(super) fn ones(words: [u64; WORDS]) -> impl Iterator<Item = usize> {
    (0..GRID_CELLS.div_ceil(64)).flat_map(move |w| {
        let mut m = words[w];
        if (w + 1) * 64 > GRID_CELLS {
            m &= (1u64 << (GRID_CELLS - w * 64)) - 1;
        }
        std::iter::from_fn(move || {
            (m != 0).then(|| {
                let t = m.trailing_zeros() as usize;
                m &= m - 1;
                w * 64 + t
            })
        })
    })
}

impl Default for LineBits {
    fn default() -> Self {
        LineBits::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windows_wrap_round_the_line() {
        let mut b = LineBits::new();
        b.set(3, 0, true);
        b.set(3, GRID_CELLS - 1, true);
        b.set(3, 70, true);
        // A window across the end of the line sees both ends.
        assert_eq!(b.window(3, GRID_CELLS - 2, 4), 0b0110);
        assert_eq!(b.window(3, 64, 10), 1 << 6);
        assert_eq!(b.window(3, 0, 64), 1);
        assert_eq!(b.window(2, 0, 64), 0);
        assert_eq!(ones(b.line(3)).collect::<Vec<_>>(), [0, 70, GRID_CELLS - 1]);
        b.set(3, 0, false);
        assert_eq!(b.window(3, GRID_CELLS - 2, 4), 0b0010);
        b.clear_pos(70);
        assert_eq!(ones(b.line(3)).collect::<Vec<_>>(), [GRID_CELLS - 1]);
        b.clear_line(3);
        assert_eq!(ones(b.line(3)).count(), 0);
    }
}
