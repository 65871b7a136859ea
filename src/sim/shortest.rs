//! The shortest collision-free path for the body on the TRUE map,
//! for the report only: the robot never sees it.
//!
//! Purpose: the random benchmark's solvability check (a path exists for the
//! body with a margin) and its path-length ratio (the robot's path over the
//! shortest one).
//!
//! Algorithm: a grid of `cell_m` cells over the room's bounding box; a cell
//! is free when a circle of `radius_m` (body plus margin) at its centre is
//! clear of every wall and obstacle ([`World::clearance`], the speaker's
//! body included). Dijkstra over the 8-connected free cells from the start's
//! cell to the first cell within `goal_m` of the goal; then the cell path is
//! shortened by string pulling: from each kept vertex, jump to the farthest
//! later vertex the circle reaches along a straight segment (checked every
//! half cell), so the length is the any-angle length, not the octile one.
//!
//! Invariants: `None` when no path exists; the returned length is the sum
//! of straight segments that are all clear for the circle at the checked
//! points.

use super::geometry::Vec2;
use super::world::World;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// A found path.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ShortestPath {
    /// Its length, m.
    pub length_m: f64,
    /// Its vertices after string pulling, start first.
    pub vertices: Vec<Vec2>,
}

#[derive(PartialEq)]
struct Node(f64, usize);
impl Eq for Node {}
impl PartialOrd for Node {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Node {
    fn cmp(&self, o: &Self) -> Ordering {
        o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
    }
}

/// The shortest path for a circle of `radius_m` from `start` to within
/// `goal_m` of `goal`, on a grid of `cell_m`.
pub(crate) fn shortest_path(
    world: &World,
    start: Vec2,
    goal: Vec2,
    goal_m: f64,
    radius_m: f64,
    cell_m: f64,
) -> Option<ShortestPath> {
    let verts = world.room().vertices();
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for v in verts {
        x0 = x0.min(v.x);
        y0 = y0.min(v.y);
        x1 = x1.max(v.x);
        y1 = y1.max(v.y);
    }
    let nx = ((x1 - x0) / cell_m).ceil() as usize + 1;
    let ny = ((y1 - y0) / cell_m).ceil() as usize + 1;
    let centre = |i: usize| Vec2::new(x0 + (i % nx) as f64 * cell_m, y0 + (i / nx) as f64 * cell_m);
    let free: Vec<bool> = (0..nx * ny)
        .map(|i| world.clearance(centre(i), radius_m).0 >= 0.0)
        .collect();
    let idx = |p: Vec2| {
        let ix = ((p.x - x0) / cell_m).round().clamp(0.0, (nx - 1) as f64) as usize;
        let iy = ((p.y - y0) / cell_m).round().clamp(0.0, (ny - 1) as f64) as usize;
        iy * nx + ix
    };
    let s = idx(start);
    let mut dist = vec![f64::INFINITY; nx * ny];
    let mut prev = vec![usize::MAX; nx * ny];
    let mut heap = BinaryHeap::new();
    dist[s] = 0.0;
    heap.push(Node(0.0, s));
    let mut reached = None;
    while let Some(Node(d, i)) = heap.pop() {
        if d > dist[i] {
            continue;
        }
        if centre(i).dist(goal) <= goal_m {
            reached = Some(i);
            break;
        }
        let (ix, iy) = ((i % nx) as i64, (i / nx) as i64);
        for (dx, dy) in crate::map::navigate::NEIGHBOURS {
            let (jx, jy) = (ix + dx, iy + dy);
            if jx < 0 || jy < 0 || jx >= nx as i64 || jy >= ny as i64 {
                continue;
            }
            let j = jy as usize * nx + jx as usize;
            if !free[j] {
                continue;
            }
            let nd = d + if dx != 0 && dy != 0 {
                cell_m * std::f64::consts::SQRT_2
            } else {
                cell_m
            };
            if nd < dist[j] {
                dist[j] = nd;
                prev[j] = i;
                heap.push(Node(nd, j));
            }
        }
    }
    let end = reached?;
    let mut cells = vec![end];
    while let Some(&c) = cells.last() {
        if prev[c] == usize::MAX {
            break;
        }
        cells.push(prev[c]);
    }
    cells.reverse();
    let mut pts: Vec<Vec2> = cells.iter().map(|&c| centre(c)).collect();
    pts[0] = start;
    let clear = |a: Vec2, b: Vec2| {
        let n = (a.dist(b) / (0.5 * cell_m)).ceil().max(1.0) as usize;
        (0..=n).all(|k| {
            let t = k as f64 / n as f64;
            let p = Vec2::new(a.x + (b.x - a.x) * t, a.y + (b.y - a.y) * t);
            world.clearance(p, radius_m).0 >= 0.0
        })
    };
    let mut vertices = vec![pts[0]];
    let mut k = 0;
    while k + 1 < pts.len() {
        let mut far = k + 1;
        for j in (k + 2..pts.len()).rev() {
            if clear(pts[k], pts[j]) {
                far = j;
                break;
            }
        }
        vertices.push(pts[far]);
        k = far;
    }
    let length_m = vertices.windows(2).map(|w| w[0].dist(w[1])).sum();
    Some(ShortestPath { length_m, vertices })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Scenario;

    #[test]
    fn an_empty_room_gives_the_straight_line_to_the_goal_circle() {
        let mut s = Scenario::builtin("empty-room").unwrap();
        s.speaker.position_m = [1.0, 2.0];
        let w = s.world().unwrap();
        let p = shortest_path(
            &w,
            Vec2::new(3.0, 2.0),
            Vec2::new(1.0, 2.0),
            0.5,
            0.32,
            0.025,
        )
        .unwrap();
        assert!((p.length_m - 1.5).abs() < 0.03, "{}", p.length_m);
    }

    #[test]
    fn a_start_walled_in_has_no_path() {
        let mut s = Scenario::builtin("empty-room").unwrap();
        s.speaker.position_m = [1.0, 2.0];
        let w = s.world().unwrap();
        // A body larger than the room.
        assert!(
            shortest_path(&w, Vec2::new(3.0, 2.0), Vec2::new(1.0, 2.0), 0.5, 5.0, 0.05).is_none()
        );
    }
}
