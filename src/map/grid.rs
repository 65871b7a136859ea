//! The scrolled log-odds occupancy grid.
//!
//! Storage: [`GRID_CELLS`]² `f32` log-odds in one boxed slice allocated at
//! construction (100 KiB; with the hit boxes, the row clock and the
//! occupied bits 218 880 B), addressed toroidally: world cell `(ix, iy)` lives
//! at `(ix mod N, iy mod N)`. The window `[ox, ox + N) × [oy, oy + N)` keeps
//! the robot's cell in its central half; when the robot leaves that half the
//! window is re-centred and only the rows and columns that enter it are
//! cleared, so scrolling copies nothing.
//!
//! Cell states: log-odds `l ≥` [`OCCUPIED_LOGODDS`] is occupied, `l ≤`
//! [`FREE_LOGODDS`] has been seen free, anything between is unknown (0 at
//! start and what every cell decays back to).
//!
//! Decay: one row per [`OccupancyGrid::decay_step`], by `exp(−Δt/τ)` for the
//! time since that row was last decayed, so every cell decays exactly and a
//! tick costs one row.
//!
//! Occupied bits: the grid keeps a bit per cell, set while the cell is
//! occupied, in both axis orders ([`super::bits`]), so a query can read a
//! row or column of up to 64 cells as one word ([`OccupancyGrid::row_bits`],
//! [`OccupancyGrid::column_bits`]) and skip the empty ones.
//!
//! Hit boxes: each cell also keeps the bounding box of the hits that fell
//! in it since it last stopped being occupied (or entered the window), in
//! steps of 1/[`BOX_STEPS`] of a cell (rounded outwards), so the governor's
//! point for the cell is the nearest part of what was actually seen there
//! ([`OccupancyGrid::nearest_seen_at`]), not the nearest corner of the
//! cell: a 4 cm cell would otherwise move a face by up to 2.8 cm towards
//! the robot, and a gap by twice that. The box is emptied when the cell stops being
//! occupied or leaves the window. A cell made occupied without a position
//! (a fold-back reading: something within the sensor's blind range) gets
//! the whole cell.
//!
//! Invariants: no allocation after [`OccupancyGrid::new`]; every stored
//! value is finite and within ±[`LOGODDS_LIMIT`]; a cell's occupied bit is
//! set exactly when its log-odds is at least [`OCCUPIED_LOGODDS`]; the
//! epoch ([`OccupancyGrid::epoch`]) changes with every change of a bit and
//! every move of the window.

use super::bits::{LineBits, ones};

/// Cells per side of the grid.
pub(crate) const GRID_CELLS: usize = 160;
/// Log-odds at or above which a cell is occupied (one hit, or a hit and one
/// grazing pass).
pub(crate) const OCCUPIED_LOGODDS: f32 = 0.4;
/// Log-odds at or below which a cell has been seen free.
pub(crate) const FREE_LOGODDS: f32 = -0.2;
/// Hit boxes are kept in steps of 1/`BOX_STEPS` of a cell.
pub(crate) const BOX_STEPS: f64 = 64.0;
/// `[x_lo, x_hi, y_lo, y_hi]` in steps from the cell's low corner; an
/// empty box has `lo > hi`.
const EMPTY_BOX: [u8; 4] = [u8::MAX, 0, u8::MAX, 0];
/// The whole cell.
const WHOLE_BOX: [u8; 4] = [0, BOX_STEPS as u8, 0, BOX_STEPS as u8];

/// Clamp of every cell, so a cell seen for minutes still heals in
/// `τ·ln(LIMIT/threshold)`.
pub(crate) const LOGODDS_LIMIT: f32 = 3.5;

const N: i64 = GRID_CELLS as i64;

/// What the grid holds at one cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Cell {
    /// Something was seen there.
    Occupied,
    /// A beam has passed through it.
    Free,
    /// Never seen, or forgotten.
    Unknown,
}

/// A cell as the governor's query reads it at each tick, worked out once
/// per walk: its centre, its low corner (m, odometry frame) and its
/// storage index (`usize::MAX` outside the window). The index holds while
/// the window stays where it is, so for one [`OccupancyGrid::epoch`]; the
/// box it leads to may widen within an epoch, so it is read at each tick.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct CellSite {
    /// Centre, m.
    pub(crate) centre: (f64, f64),
    corner: (f64, f64),
    index: usize,
}

/// The grid. See the module documentation.
#[derive(Debug, Clone)]
pub struct OccupancyGrid {
    cells: Box<[f32]>,
    /// Hit box per cell, same indexing as `cells`.
    boxes: Box<[[u8; 4]]>,
    row_time_s: Box<[f64]>,
    /// Occupied bits: line = storage x, position = storage y.
    by_x: LineBits,
    /// The same bits transposed.
    by_y: LineBits,
    cell_m: f64,
    origin: (i64, i64),
    /// Storage slot of `origin` on each axis (`origin mod N`), kept with
    /// it so that indexing needs no division.
    origin_slot: (usize, usize),
    now_s: f64,
    next_row: usize,
    /// Bumped whenever an occupied bit changes or the window moves, so a
    /// memo of the bits ([`super::ring_cache`]) knows it is stale.
    epoch: u64,
}

impl OccupancyGrid {
    /// An all-unknown grid of `cell_m` cells centred on the origin.
    pub(crate) fn new(cell_m: f64) -> OccupancyGrid {
        OccupancyGrid {
            cells: vec![0.0; GRID_CELLS * GRID_CELLS].into_boxed_slice(),
            boxes: vec![EMPTY_BOX; GRID_CELLS * GRID_CELLS].into_boxed_slice(),
            row_time_s: vec![0.0; GRID_CELLS].into_boxed_slice(),
            by_x: LineBits::new(),
            by_y: LineBits::new(),
            cell_m,
            origin: (-N / 2, -N / 2),
            origin_slot: slots((-N / 2, -N / 2)),
            now_s: 0.0,
            next_row: 0,
            epoch: 0,
        }
    }

    /// Changes whenever an occupied bit changes or the window moves (never
    /// otherwise): two equal readings bracket an unchanged set of bits.
    pub(crate) fn epoch(&self) -> u64 {
        self.epoch
    }

    #[cfg(test)]
    /// Bytes the grid holds on the heap.
    pub(crate) fn heap_bytes(&self) -> usize {
        std::mem::size_of_val(&*self.cells)
            + std::mem::size_of_val(&*self.boxes)
            + std::mem::size_of_val(&*self.row_time_s)
            + 2 * LineBits::HEAP_BYTES
    }

    /// The window's corner: world cell of storage offset (0, 0).
    pub(crate) fn origin(&self) -> (i64, i64) {
        self.origin
    }

    /// Edge of a cell, m.
    pub(crate) fn cell_m(&self) -> f64 {
        self.cell_m
    }

    /// Forgets everything and takes `cell_m` (no allocation).
    pub(crate) fn clear(&mut self, cell_m: f64) {
        self.cells.fill(0.0);
        self.boxes.fill(EMPTY_BOX);
        self.by_x.clear();
        self.by_y.clear();
        self.row_time_s.fill(self.now_s);
        self.cell_m = cell_m;
        self.origin = (-N / 2, -N / 2);
        self.origin_slot = slots(self.origin);
        self.epoch = self.epoch.wrapping_add(1);
    }

    /// The world cell holding `(x, y)` (odometry frame).
    pub(crate) fn cell_of(&self, x_m: f64, y_m: f64) -> (i64, i64) {
        (
            (x_m / self.cell_m).floor() as i64,
            (y_m / self.cell_m).floor() as i64,
        )
    }

    /// Centre of world cell `c`, m.
    pub(crate) fn centre(&self, c: (i64, i64)) -> (f64, f64) {
        (
            (c.0 as f64 + 0.5) * self.cell_m,
            (c.1 as f64 + 0.5) * self.cell_m,
        )
    }

    fn index(&self, c: (i64, i64)) -> Option<usize> {
        let (dx, dy) = (c.0 - self.origin.0, c.1 - self.origin.1);
        if !(0..N).contains(&dx) || !(0..N).contains(&dy) {
            return None;
        }
        let (sx, sy) = self.origin_slot;
        Some(wrap(dx as usize + sx) * GRID_CELLS + wrap(dy as usize + sy))
    }

    /// Log-odds of world cell `c` (0, unknown, outside the window).
    pub(crate) fn logodds(&self, c: (i64, i64)) -> f32 {
        self.index(c).map_or(0.0, |i| self.cells[i])
    }

    /// State of world cell `c`.
    pub(crate) fn state(&self, c: (i64, i64)) -> Cell {
        let l = self.logodds(c);
        if l >= OCCUPIED_LOGODDS {
            Cell::Occupied
        } else if l <= FREE_LOGODDS {
            Cell::Free
        } else {
            Cell::Unknown
        }
    }

    /// Adds `delta` to world cell `c` (ignored outside the window).
    pub(crate) fn add(&mut self, c: (i64, i64), delta: f32) {
        self.add_at(c, delta);
    }

    /// [`Self::add`]; the cell's storage index, `None` outside the window.
    fn add_at(&mut self, c: (i64, i64), delta: f32) -> Option<usize> {
        let i = self.index(c);
        if let Some(i) = i {
            let was = self.cells[i] >= OCCUPIED_LOGODDS;
            self.cells[i] = (self.cells[i] + delta).clamp(-LOGODDS_LIMIT, LOGODDS_LIMIT);
            let now = self.cells[i] >= OCCUPIED_LOGODDS;
            if was != now {
                self.by_x.set(i / GRID_CELLS, i % GRID_CELLS, now);
                self.by_y.set(i % GRID_CELLS, i / GRID_CELLS, now);
                self.epoch = self.epoch.wrapping_add(1);
                if !now {
                    self.boxes[i] = EMPTY_BOX;
                }
            }
        }
        i
    }

    /// Adds a hit's `delta` to world cell `c` and widens its hit box to
    /// hold `at` (odometry frame; `None`: somewhere in the cell, so all of
    /// it). Ignored outside the window.
    pub(crate) fn add_hit(&mut self, c: (i64, i64), delta: f32, at: Option<(f64, f64)>) {
        let Some(i) = self.add_at(c, delta) else {
            return;
        };
        let seen = match at {
            Some((x, y)) => {
                let f = |v: f64, lo: i64| (v / self.cell_m - lo as f64) * BOX_STEPS;
                let (fx, fy) = (f(x, c.0), f(y, c.1));
                // Outwards, and inside the cell whatever the rounding.
                let q = |v: f64, up: bool| {
                    let r = if up { v.ceil() } else { v.floor() };
                    r.clamp(0.0, BOX_STEPS) as u8
                };
                [q(fx, false), q(fx, true), q(fy, false), q(fy, true)]
            }
            None => WHOLE_BOX,
        };
        let b = &mut self.boxes[i];
        *b = [
            b[0].min(seen[0]),
            b[1].max(seen[1]),
            b[2].min(seen[2]),
            b[3].max(seen[3]),
        ];
    }

    /// What the governor's query reads of world cell `c` at each tick
    /// ([`CellSite`]; a cell outside the window has no box).
    #[inline]
    pub(crate) fn site(&self, c: (i64, i64)) -> CellSite {
        CellSite {
            centre: self.centre(c),
            corner: (c.0 as f64 * self.cell_m, c.1 as f64 * self.cell_m),
            index: self.index(c).unwrap_or(usize::MAX),
        }
    }

    /// [`Self::nearest_seen_at`] of world cell `c`.
    #[cfg(test)]
    pub(crate) fn nearest_seen(&self, c: (i64, i64), to: (f64, f64)) -> Option<(f64, f64)> {
        self.nearest_seen_at(&self.site(c), to)
    }

    /// The point of the hit box of the cell at `site` (taken from this
    /// grid in the present epoch) nearest to `to` (odometry frame), or
    /// `None` when the cell holds no box (outside the window, or occupied
    /// without a hit, as a test may make it).
    #[inline]
    pub(crate) fn nearest_seen_at(&self, site: &CellSite, to: (f64, f64)) -> Option<(f64, f64)> {
        let b = *self.boxes.get(site.index)?;
        if b[0] > b[1] || b[2] > b[3] {
            return None;
        }
        let step = self.cell_m / BOX_STEPS;
        let (x0, y0) = site.corner;
        // `f64::clamp` without its check: `lo ≤ hi` (the box is not empty).
        let span = |o: f64, lo: u8, hi: u8, v: f64| {
            let (lo, hi) = (o + f64::from(lo) * step, o + f64::from(hi) * step);
            if v < lo {
                lo
            } else if v > hi {
                hi
            } else {
                v
            }
        };
        Some((span(x0, b[0], b[1], to.0), span(y0, b[2], b[3], to.1)))
    }

    /// Marks world cell `c` as surely free (the clamp) unless it is
    /// occupied, which it keeps (ignored outside the window).
    pub(crate) fn mark_free(&mut self, c: (i64, i64)) {
        if let Some(i) = self.index(c) {
            if self.cells[i] < OCCUPIED_LOGODDS {
                self.cells[i] = -LOGODDS_LIMIT;
            }
        }
    }

    /// Occupied bits of the cells `(from + t, y)`, `t < len ≤ 64`, as bit
    /// `t`; cells outside the window read 0.
    #[inline]
    pub(crate) fn row_bits(&self, y: i64, from: i64, len: usize) -> u64 {
        let (o, s) = (self.origin, self.origin_slot);
        span(&self.by_y, (y - o.1, s.1), from - o.0, s.0, len)
    }

    /// Occupied bits of the cells `(x, from + t)`, `t < len ≤ 64`, as bit
    /// `t`; cells outside the window read 0.
    #[inline]
    pub(crate) fn column_bits(&self, x: i64, from: i64, len: usize) -> u64 {
        let (o, s) = (self.origin, self.origin_slot);
        span(&self.by_x, (x - o.0, s.0), from - o.1, s.1, len)
    }

    /// Every occupied world cell of the window (for plots), by storage
    /// column.
    pub(crate) fn occupied_cells(&self) -> impl Iterator<Item = (i64, i64)> + '_ {
        let ((ox, oy), (sx, sy)) = (self.origin, self.origin_slot);
        (0..GRID_CELLS).flat_map(move |dx| {
            let line = self.by_x.line(wrap(dx + sx));
            ones(line).map(move |slot| {
                let dy = wrap(slot + GRID_CELLS - sy);
                (ox + dx as i64, oy + dy as i64)
            })
        })
    }

    /// Keeps `(x, y)` in the window's central half, clearing what enters.
    pub(crate) fn follow(&mut self, x_m: f64, y_m: f64) {
        let (rx, ry) = self.cell_of(x_m, y_m);
        let inside = |r: i64, o: i64| (N / 4..3 * N / 4).contains(&(r - o));
        if inside(rx, self.origin.0) && inside(ry, self.origin.1) {
            return;
        }
        let new = (rx - N / 2, ry - N / 2);
        let old = self.origin;
        // Columns (x) entering the window: every cell of them.
        for ix in new.0..new.0 + N {
            if !(old.0..old.0 + N).contains(&ix) {
                let line = ix.rem_euclid(N) as usize;
                let r = line * GRID_CELLS;
                self.cells[r..r + GRID_CELLS].fill(0.0);
                self.boxes[r..r + GRID_CELLS].fill(EMPTY_BOX);
                self.by_x.clear_line(line);
                self.by_y.clear_pos(line);
            }
        }
        // Rows (y) entering it.
        for iy in new.1..new.1 + N {
            if !(old.1..old.1 + N).contains(&iy) {
                let col = iy.rem_euclid(N) as usize;
                for ix in 0..GRID_CELLS {
                    self.cells[ix * GRID_CELLS + col] = 0.0;
                    self.boxes[ix * GRID_CELLS + col] = EMPTY_BOX;
                }
                self.by_y.clear_line(col);
                self.by_x.clear_pos(col);
            }
        }
        self.origin = new;
        self.origin_slot = slots(new);
        self.epoch = self.epoch.wrapping_add(1);
    }

    /// Advances the clock by `dt_s` and decays the next row towards unknown
    /// with time constant `tau_s`.
    pub(crate) fn decay_step(&mut self, dt_s: f64, tau_s: f64) {
        self.now_s += dt_s;
        let r = self.next_row;
        let f = (-(self.now_s - self.row_time_s[r]) / tau_s).exp() as f32;
        for l in &mut self.cells[r * GRID_CELLS..(r + 1) * GRID_CELLS] {
            *l *= f;
        }
        // Decay only lowers |l|: an occupied cell may stop being one.
        for y in ones(self.by_x.line(r)) {
            if self.cells[r * GRID_CELLS + y] < OCCUPIED_LOGODDS {
                self.boxes[r * GRID_CELLS + y] = EMPTY_BOX;
                self.by_x.set(r, y, false);
                self.by_y.set(y, r, false);
                self.epoch = self.epoch.wrapping_add(1);
            }
        }
        self.row_time_s[r] = self.now_s;
        self.next_row = (r + 1) % GRID_CELLS;
    }

    /// The grid's clock, s.
    pub(crate) fn now_s(&self) -> f64 {
        self.now_s
    }
}

/// `origin mod N` on both axes.
fn slots(origin: (i64, i64)) -> (usize, usize) {
    (
        origin.0.rem_euclid(N) as usize,
        origin.1.rem_euclid(N) as usize,
    )
}

/// A slot sum `< 2·GRID_CELLS` back into `0..GRID_CELLS`.
fn wrap(v: usize) -> usize {
    if v >= GRID_CELLS { v - GRID_CELLS } else { v }
}

/// Bits of window positions `from .. from + len` (`len ≤ 64`) of window
/// line `line.0`, as offsets from the window's corner, whose storage slots
/// are `line.1` and `pos_slot`; 0 for what lies outside the window.
#[inline]
fn span(bits: &LineBits, line: (i64, usize), from: i64, pos_slot: usize, len: usize) -> u64 {
    let (line, line_slot) = line;
    if !(0..N).contains(&line) {
        return 0;
    }
    let lo = from.max(0);
    let hi = (from + len as i64).min(N);
    if lo >= hi {
        return 0;
    }
    let w = bits.window(
        wrap(line as usize + line_slot),
        wrap(lo as usize + pos_slot),
        (hi - lo) as usize,
    );
    w << (lo - from)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// One mutation of the grid, for the bits' property test.
    #[derive(Debug, Clone)]
    enum Op {
        Add((i64, i64), f32),
        Decay(f64),
        Follow(f64, f64),
    }

    fn op() -> impl Strategy<Value = Op> {
        let c = (-90i64..90, -90i64..90);
        prop_oneof![
            6 => (c, -1.5f32..1.5).prop_map(|(c, d)| Op::Add(c, d)),
            2 => (0.0f64..2.0).prop_map(Op::Decay),
            1 => (-4.0f64..4.0, -4.0f64..4.0).prop_map(|(x, y)| Op::Follow(x, y)),
        ]
    }

    /// Every cell of the window and a ring beyond it: the row and column
    /// bits read exactly what [`OccupancyGrid::state`] says.
    fn bits_match_cells(g: &OccupancyGrid) -> Result<(), TestCaseError> {
        let (ox, oy) = g.origin;
        for y in oy - 2..oy + N + 2 {
            for from in (ox - 2..ox + N + 2).step_by(61) {
                let w = g.row_bits(y, from, 61);
                for t in 0..61 {
                    let c = (from + t, y);
                    let occupied = g.state(c) == Cell::Occupied;
                    prop_assert_eq!((w >> t) & 1 == 1, occupied, "row at {:?}", c);
                }
            }
        }
        for x in ox - 2..ox + N + 2 {
            for from in (oy - 2..oy + N + 2).step_by(64) {
                let w = g.column_bits(x, from, 64);
                for t in 0..64 {
                    let c = (x, from + i64::from(t));
                    let occupied = g.state(c) == Cell::Occupied;
                    prop_assert_eq!((w >> t) & 1 == 1, occupied, "column at {:?}", c);
                }
            }
        }
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        #[test]
        fn occupied_bits_follow_every_mutation(ops in proptest::collection::vec(op(), 1..120)) {
            let mut g = OccupancyGrid::new(0.04);
            for o in ops {
                match o {
                    Op::Add(c, d) => g.add(c, d),
                    // Many rows at once, so decay crosses the threshold.
                    Op::Decay(dt) => (0..40).for_each(|_| g.decay_step(dt, 1.0)),
                    Op::Follow(x, y) => g.follow(x, y),
                }
            }
            bits_match_cells(&g)?;
            let mut listed: Vec<_> = g.occupied_cells().collect();
            listed.sort_unstable();
            let (ox, oy) = g.origin;
            let mut scanned = Vec::new();
            for x in ox..ox + N {
                for y in oy..oy + N {
                    if g.state((x, y)) == Cell::Occupied {
                        scanned.push((x, y));
                    }
                }
            }
            prop_assert_eq!(listed, scanned);
        }
    }

    #[test]
    fn cells_are_unknown_until_seen_and_clamped() {
        let mut g = OccupancyGrid::new(0.04);
        assert_eq!(g.state((0, 0)), Cell::Unknown);
        g.add((0, 0), 0.85);
        assert_eq!(g.state((0, 0)), Cell::Occupied);
        g.add((1, 0), -0.4);
        assert_eq!(g.state((1, 0)), Cell::Free);
        for _ in 0..100 {
            g.add((0, 0), 0.85);
        }
        assert_eq!(g.logodds((0, 0)), LOGODDS_LIMIT);
        assert_eq!(
            g.heap_bytes(),
            GRID_CELLS * GRID_CELLS * (4 + 4) + GRID_CELLS * 8 + 2 * GRID_CELLS * 5 * 8
        );
    }

    proptest! {
        /// The hit box holds every hit since the cell last stopped being
        /// occupied: its nearest point to any place is inside the cell and
        /// no farther
        /// than any of those hits, and within a box step of the nearest of
        /// them; a cell that stopped being occupied starts a new box.
        #[test]
        fn the_hit_box_is_the_nearest_of_the_hits(
            hits in proptest::collection::vec((0.0f64..1.0, 0.0f64..1.0), 1..6),
            to in (-0.3f64..0.3, -0.3f64..0.3),
            stale in (0.0f64..1.0, 0.0f64..1.0),
        ) {
            let cell = 0.04;
            let mut g = OccupancyGrid::new(cell);
            let c = (2, -3);
            let world = |(u, v): (f64, f64)| ((2.0 + u) * cell, (-3.0 + v) * cell);
            // An old hit, then the cell freed below occupied: forgotten.
            g.add_hit(c, 0.85, Some(world(stale)));
            g.add(c, -0.85);
            prop_assert!(g.nearest_seen(c, to).is_none());
            for &h in &hits {
                g.add_hit(c, 0.85, Some(world(h)));
            }
            let (px, py) = g.nearest_seen(c, to).expect("occupied with hits");
            let d = (px - to.0).hypot(py - to.1);
            let nearest = hits.iter().map(|&h| {
                let (x, y) = world(h);
                (x - to.0).hypot(y - to.1)
            }).fold(f64::INFINITY, f64::min);
            prop_assert!(d <= nearest + 1e-12, "{d} > {nearest}");
            let (lo, hi) = (world((0.0, 0.0)), world((1.0, 1.0)));
            prop_assert!(px >= lo.0 - 1e-12 && px <= hi.0 + 1e-12 && py >= lo.1 - 1e-12 && py <= hi.1 + 1e-12);
            // One hit: the point is the hit itself, to a box step.
            let mut one = OccupancyGrid::new(cell);
            one.add_hit(c, 0.85, Some(world(hits[0])));
            let (qx, qy) = one.nearest_seen(c, to).expect("occupied");
            let (hx, hy) = world(hits[0]);
            let step = cell / BOX_STEPS * std::f64::consts::SQRT_2;
            prop_assert!((qx - hx).hypot(qy - hy) <= step + 1e-12);
        }
    }

    #[test]
    fn hit_boxes_leave_with_their_cells() {
        let mut g = OccupancyGrid::new(0.04);
        let (x, y) = (0.41, 0.013);
        let c = g.cell_of(x, y);
        g.add_hit(c, 1.0, Some((x, y)));
        assert!(g.nearest_seen(c, (0.0, 0.0)).is_some());
        // Decay below occupied (every row decayed over 10 τ).
        for _ in 0..GRID_CELLS {
            g.decay_step(1.0, 0.1);
        }
        assert_eq!(g.state(c), Cell::Unknown);
        g.add(c, 1.0);
        assert_eq!(g.nearest_seen(c, (0.0, 0.0)), None, "decayed box kept");
        // Scrolled out and back: cleared.
        g.add_hit(c, 1.0, Some((x, y)));
        g.follow(10.0, 0.0);
        g.follow(0.0, 0.0);
        g.add(c, 1.0);
        assert_eq!(g.nearest_seen(c, (0.0, 0.0)), None, "scrolled box kept");
        // A hit without a position: the whole cell.
        g.add_hit(c, 1.0, None);
        let corner = g.nearest_seen(c, (-1.0, -1.0)).expect("whole cell");
        assert_eq!(corner, (c.0 as f64 * 0.04, c.1 as f64 * 0.04));
        g.clear(0.04);
        g.add(c, 1.0);
        assert_eq!(g.nearest_seen(c, (0.0, 0.0)), None, "cleared box kept");
    }

    #[test]
    fn scrolling_keeps_what_stays_and_clears_what_enters() {
        let mut g = OccupancyGrid::new(0.04);
        g.add((10, 10), 1.0);
        g.add((-70, 0), 1.0);
        // Move 3 m in +x: the window re-centres; (10, 10) stays, the cell
        // 2.8 m behind leaves it.
        g.follow(3.0, 0.0);
        assert_eq!(g.state((10, 10)), Cell::Occupied);
        assert_eq!(g.state((-70, 0)), Cell::Unknown);
        // The storage slot of (-70, 0) is now world cell (90, 0): cleared.
        assert_eq!(g.state((90, 0)), Cell::Unknown);
        // Back again: the old cell does not come back.
        g.follow(0.0, 0.0);
        assert_eq!(g.state((-70, 0)), Cell::Unknown);
        assert_eq!(g.state((10, 10)), Cell::Occupied);
    }

    #[test]
    fn decay_heals_every_cell_at_the_time_constant() {
        let mut g = OccupancyGrid::new(0.04);
        g.add((5, 5), 1.0);
        g.add((-5, 7), -1.0);
        let dt = 0.005;
        for _ in 0..(GRID_CELLS * 20) {
            g.decay_step(dt, 10.0);
        }
        // 16 s at τ = 10 s: e^{-1.6} within one row period.
        let expect = (-1.6f64).exp() as f32;
        for c in [(5, 5), (-5, 7)] {
            let l = g.logodds(c).abs();
            assert!((l - expect).abs() < 0.03, "{c:?}: {l} vs {expect}");
        }
    }
}
