//! The scrolled log-odds occupancy grid.
//!
//! Storage: [`GRID_CELLS`]² `f32` log-odds in one boxed slice allocated at
//! construction (100 KiB), addressed toroidally: world cell `(ix, iy)` lives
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
//! Invariants: no allocation after [`OccupancyGrid::new`]; every stored
//! value is finite and within ±[`LOGODDS_LIMIT`].

/// Cells per side of the grid.
pub const GRID_CELLS: usize = 160;
/// Log-odds at or above which a cell is occupied (one hit, or a hit and one
/// grazing pass).
pub const OCCUPIED_LOGODDS: f32 = 0.4;
/// Log-odds at or below which a cell has been seen free.
pub const FREE_LOGODDS: f32 = -0.2;
/// Clamp of every cell, so a cell seen for minutes still heals in
/// `τ·ln(LIMIT/threshold)`.
pub const LOGODDS_LIMIT: f32 = 3.5;

const N: i64 = GRID_CELLS as i64;

/// What the grid holds at one cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cell {
    /// Something was seen there.
    Occupied,
    /// A beam has passed through it.
    Free,
    /// Never seen, or forgotten.
    Unknown,
}

/// The grid. See the module documentation.
#[derive(Debug, Clone)]
pub struct OccupancyGrid {
    cells: Box<[f32]>,
    row_time_s: Box<[f64]>,
    cell_m: f64,
    origin: (i64, i64),
    now_s: f64,
    next_row: usize,
}

impl OccupancyGrid {
    /// An all-unknown grid of `cell_m` cells centred on the origin.
    pub fn new(cell_m: f64) -> OccupancyGrid {
        OccupancyGrid {
            cells: vec![0.0; GRID_CELLS * GRID_CELLS].into_boxed_slice(),
            row_time_s: vec![0.0; GRID_CELLS].into_boxed_slice(),
            cell_m,
            origin: (-N / 2, -N / 2),
            now_s: 0.0,
            next_row: 0,
        }
    }

    /// Bytes the grid holds on the heap.
    pub fn heap_bytes(&self) -> usize {
        std::mem::size_of_val(&*self.cells) + std::mem::size_of_val(&*self.row_time_s)
    }

    /// Edge of a cell, m.
    pub fn cell_m(&self) -> f64 {
        self.cell_m
    }

    /// Forgets everything and takes `cell_m` (no allocation).
    pub fn clear(&mut self, cell_m: f64) {
        self.cells.fill(0.0);
        self.row_time_s.fill(self.now_s);
        self.cell_m = cell_m;
        self.origin = (-N / 2, -N / 2);
    }

    /// The world cell holding `(x, y)` (odometry frame).
    pub fn cell_of(&self, x_m: f64, y_m: f64) -> (i64, i64) {
        (
            (x_m / self.cell_m).floor() as i64,
            (y_m / self.cell_m).floor() as i64,
        )
    }

    /// Centre of world cell `c`, m.
    pub fn centre(&self, c: (i64, i64)) -> (f64, f64) {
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
        Some((c.0.rem_euclid(N) * N + c.1.rem_euclid(N)) as usize)
    }

    /// Log-odds of world cell `c` (0, unknown, outside the window).
    pub fn logodds(&self, c: (i64, i64)) -> f32 {
        self.index(c).map_or(0.0, |i| self.cells[i])
    }

    /// State of world cell `c`.
    pub fn state(&self, c: (i64, i64)) -> Cell {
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
    pub fn add(&mut self, c: (i64, i64), delta: f32) {
        if let Some(i) = self.index(c) {
            self.cells[i] = (self.cells[i] + delta).clamp(-LOGODDS_LIMIT, LOGODDS_LIMIT);
        }
    }

    /// Keeps `(x, y)` in the window's central half, clearing what enters.
    pub fn follow(&mut self, x_m: f64, y_m: f64) {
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
                let r = ix.rem_euclid(N) as usize * GRID_CELLS;
                self.cells[r..r + GRID_CELLS].fill(0.0);
            }
        }
        // Rows (y) entering it.
        for iy in new.1..new.1 + N {
            if !(old.1..old.1 + N).contains(&iy) {
                let col = iy.rem_euclid(N) as usize;
                for ix in 0..GRID_CELLS {
                    self.cells[ix * GRID_CELLS + col] = 0.0;
                }
            }
        }
        self.origin = new;
    }

    /// Advances the clock by `dt_s` and decays the next row towards unknown
    /// with time constant `tau_s`.
    pub fn decay_step(&mut self, dt_s: f64, tau_s: f64) {
        self.now_s += dt_s;
        let r = self.next_row;
        let f = (-(self.now_s - self.row_time_s[r]) / tau_s).exp() as f32;
        for l in &mut self.cells[r * GRID_CELLS..(r + 1) * GRID_CELLS] {
            *l *= f;
        }
        self.row_time_s[r] = self.now_s;
        self.next_row = (r + 1) % GRID_CELLS;
    }

    /// The grid's clock, s.
    pub fn now_s(&self) -> f64 {
        self.now_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        assert_eq!(g.heap_bytes(), GRID_CELLS * GRID_CELLS * 4 + GRID_CELLS * 8);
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
