//! The governor's query over the occupied bits (its per-tick
//! cost): the occupied cells of the Chebyshev rings round the robot, in
//! exactly the order of the cell-by-cell scan in
//! [`super::ObstacleMap::obstacles`], without reading the empty cells.
//!
//! Algorithm ([`occupied_rings`]): gather the square's rows once, one
//! `u128` per row (bit `t`: cell `x0 + t`), with two summaries: the rows
//! that hold any bit and the columns that do. Ring `k` is then its two rows
//! `cy ∓ k` masked to `cx ± k`, walked by set bit, and — only when a
//! summary column says either of its columns holds a bit — its two columns,
//! walked over the non-empty rows. An empty neighbourhood costs the gather
//! alone. Squares wider than [`MAX_SIDE`] (unvalidated parameters) take
//! the ring-by-ring reads of [`ring_occupied`].
//!
//! Invariants: the visit order is the full scan's (rows `cy ∓ k`
//! interleaved by `x`, then columns `cx ∓ k` interleaved by `y`); stack
//! only, no allocation; pure.

use super::grid::OccupancyGrid;

/// Widest square gathered as one `u128` per row (validated `[map]` values
/// give at most 2·⌈1.2 / 0.03⌉ + 3 = 83).
pub(super) const MAX_SIDE: usize = 127;

/// `n` low bits (`n < 128`).
fn low(n: usize) -> u128 {
    (1u128 << n) - 1
}

/// Visits the occupied cells of rings `1..=rings` round `centre`, nearest
/// ring first, in the full scan's order; `false` as soon as `visit` says
/// stop.
pub(super) fn occupied_rings(
    g: &OccupancyGrid,
    centre: (i64, i64),
    rings: i64,
    visit: &mut impl FnMut((i64, i64)) -> bool,
) -> bool {
    let side = (2 * rings + 1) as usize;
    if side > MAX_SIDE {
        return (1..=rings).all(|k| ring_occupied(g, centre, k, visit));
    }
    let (x0, y0) = (centre.0 - rings, centre.1 - rings);
    let mut rows = [0u128; MAX_SIDE];
    let (mut any_row, mut any_column) = (0u128, 0u128);
    for (j, row) in rows[..side].iter_mut().enumerate() {
        let y = y0 + j as i64;
        let lo = g.row_bits(y, x0, side.min(64));
        let hi = if side > 64 {
            g.row_bits(y, x0 + 64, side - 64)
        } else {
            0
        };
        *row = u128::from(lo) | (u128::from(hi) << 64);
        any_column |= *row;
        any_row |= u128::from(*row != 0) << j;
    }
    if any_row == 0 {
        return true;
    }
    let c = rings as usize;
    let at = |t: usize, j: usize| (x0 + t as i64, y0 + j as i64);
    for k in 1..=c {
        // The two rows, x from c − k to c + k.
        let (lo, hi) = (c - k, c + k);
        let (a, b) = (rows[lo], rows[hi]);
        let mut m = (a | b) & (low(2 * k + 1) << lo);
        while m != 0 {
            let t = m.trailing_zeros() as usize;
            if (a >> t) & 1 == 1 && !visit(at(t, lo)) {
                return false;
            }
            if (b >> t) & 1 == 1 && !visit(at(t, hi)) {
                return false;
            }
            m &= m - 1;
        }
        // The two columns, y from c − k + 1 to c + k − 1.
        if (any_column >> lo) & 1 == 0 && (any_column >> hi) & 1 == 0 {
            continue;
        }
        let mut m = any_row & (low(2 * k - 1) << (lo + 1));
        while m != 0 {
            let j = m.trailing_zeros() as usize;
            if (rows[j] >> lo) & 1 == 1 && !visit(at(lo, j)) {
                return false;
            }
            if (rows[j] >> hi) & 1 == 1 && !visit(at(hi, j)) {
                return false;
            }
            m &= m - 1;
        }
    }
    true
}

/// Visits the occupied cells of Chebyshev ring `k` round `centre` in the
/// order of the full scan in [`super::ObstacleMap::obstacles`]: the two rows
/// `y = cy ∓ k` interleaved by `x`, then the two columns `x = cx ∓ k`
/// interleaved by `y`. `false` as soon as `visit` says stop.
fn ring_occupied(
    g: &OccupancyGrid,
    centre: (i64, i64),
    k: i64,
    visit: &mut impl FnMut((i64, i64)) -> bool,
) -> bool {
    let (cx, cy) = centre;
    let rows = |from, len| (g.row_bits(cy - k, from, len), g.row_bits(cy + k, from, len));
    let columns = |from, len| {
        (
            g.column_bits(cx - k, from, len),
            g.column_bits(cx + k, from, len),
        )
    };
    line_pair(
        rows,
        |x| [(x, cy - k), (x, cy + k)],
        (cx - k, cx + k + 1),
        visit,
    ) && line_pair(
        columns,
        |y| [(cx - k, y), (cx + k, y)],
        (cy - k + 1, cy + k),
        visit,
    )
}

/// Two parallel lines over `range` (`[from, end)`): `bits(from, len)`
/// gives both lines' occupied bits, `cell(t)` the two cells at position
/// `t`; visits the occupied ones, position by position, first line first.
fn line_pair(
    bits: impl Fn(i64, usize) -> (u64, u64),
    cell: impl Fn(i64) -> [(i64, i64); 2],
    range: (i64, i64),
    visit: &mut impl FnMut((i64, i64)) -> bool,
) -> bool {
    let (mut from, end) = range;
    while from < end {
        let len = (end - from).min(64) as usize;
        let (a, b) = bits(from, len);
        let mut m = a | b;
        while m != 0 {
            let t = m.trailing_zeros();
            let [ca, cb] = cell(from + i64::from(t));
            if (a >> t) & 1 == 1 && !visit(ca) {
                return false;
            }
            if (b >> t) & 1 == 1 && !visit(cb) {
                return false;
            }
            m &= m - 1;
        }
        from += len as i64;
    }
    true
}
