//! Plane geometry for the simulator: vectors, segments, simple polygons.
//!
//! Purpose: the primitives the world model is built from — ray casting,
//! point/segment distances, point-in-polygon, and the "does this segment pass
//! through the inside of that polygon" test that sound line-of-sight and the
//! diffraction visibility graph rely on.
//!
//! Algorithm:
//! - Ray–segment intersection by solving `o + t·d = a + u·(b − a)` with 2-D
//!   cross products; a polygon's ray cast is the nearest hit over its edges.
//! - Point-in-polygon by the even–odd crossing rule.
//! - Segment-through-interior: collect every parameter `t ∈ [0, 1]` at which
//!   the segment meets the polygon's boundary (crossings, touches, the ends of
//!   collinear overlaps), sort them in a fixed stack array, and test the
//!   midpoint of every sub-interval for being strictly inside (farther than
//!   [`EPS_M`] from the boundary). Touching a vertex or grazing along an edge
//!   therefore does not count as passing through, which is exactly what a
//!   path that bends around an obstacle corner needs.
//!
//! Invariants:
//! - A [`Polygon`] is simple (no self-intersection), has 3 to
//!   [`MAX_POLYGON_VERTICES`] finite vertices, non-zero area, and is stored
//!   counter-clockwise. Its bounding circle encloses every vertex.
//! - Nothing here allocates after a polygon is built.

use super::SimError;
use std::ops::{Add, AddAssign, Mul, Neg, Sub};

/// Geometric tolerance in metres: distances below this count as touching.
pub(crate) const EPS_M: f64 = 1e-7;

/// Most vertices a polygon may have (keeps the per-call scratch on the stack).
pub(crate) const MAX_POLYGON_VERTICES: usize = 64;

/// A 2-D vector or point, metres (world frame unless stated).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Vec2 {
    /// x component.
    pub x: f64,
    /// y component.
    pub y: f64,
}

impl Vec2 {
    /// The zero vector.
    pub(crate) const ZERO: Vec2 = Vec2 { x: 0.0, y: 0.0 };

    /// A vector from its components.
    pub const fn new(x: f64, y: f64) -> Vec2 {
        Vec2 { x, y }
    }

    /// From an `[x, y]` array (the scenario files' form).
    pub const fn from_array(a: [f64; 2]) -> Vec2 {
        Vec2 { x: a[0], y: a[1] }
    }

    /// The unit vector at `angle_rad` counter-clockwise from +x.
    pub fn from_angle(angle_rad: f64) -> Vec2 {
        let (s, c) = angle_rad.sin_cos();
        Vec2 { x: c, y: s }
    }

    /// Dot product.
    pub(crate) fn dot(self, o: Vec2) -> f64 {
        self.x * o.x + self.y * o.y
    }

    /// z component of the 3-D cross product (positive when `o` is
    /// counter-clockwise from `self`).
    pub(crate) fn cross(self, o: Vec2) -> f64 {
        self.x * o.y - self.y * o.x
    }

    /// Squared length.
    pub(crate) fn norm_sq(self) -> f64 {
        self.dot(self)
    }

    /// Length (`sqrt(x² + y²)`: no overflow guard, `hypot` is several
    /// times slower and room-sized values cannot overflow).
    pub(crate) fn norm(self) -> f64 {
        self.norm_sq().sqrt()
    }

    /// Distance to `o`.
    pub fn dist(self, o: Vec2) -> f64 {
        (self - o).norm()
    }

    /// The vector rotated by `angle_rad` counter-clockwise.
    pub(crate) fn rotated(self, angle_rad: f64) -> Vec2 {
        let (s, c) = angle_rad.sin_cos();
        Vec2 {
            x: c * self.x - s * self.y,
            y: s * self.x + c * self.y,
        }
    }

    #[cfg(test)]
    /// The vector rotated by +90°.
    pub(crate) fn perp(self) -> Vec2 {
        Vec2 {
            x: -self.y,
            y: self.x,
        }
    }

    /// Angle from +x, counter-clockwise, in (−π, π].
    pub(crate) fn angle(self) -> f64 {
        self.y.atan2(self.x)
    }

    /// Both components finite.
    pub(crate) fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
}

impl Add for Vec2 {
    type Output = Vec2;
    fn add(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x + o.x, self.y + o.y)
    }
}

impl AddAssign for Vec2 {
    fn add_assign(&mut self, o: Vec2) {
        self.x += o.x;
        self.y += o.y;
    }
}

impl Sub for Vec2 {
    type Output = Vec2;
    fn sub(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x - o.x, self.y - o.y)
    }
}

impl Mul<f64> for Vec2 {
    type Output = Vec2;
    fn mul(self, k: f64) -> Vec2 {
        Vec2::new(self.x * k, self.y * k)
    }
}

impl Neg for Vec2 {
    type Output = Vec2;
    fn neg(self) -> Vec2 {
        Vec2::new(-self.x, -self.y)
    }
}

/// A line segment from `a` to `b`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Start point.
    pub a: Vec2,
    /// End point.
    pub b: Vec2,
}

impl Segment {
    /// A segment between two points.
    pub(crate) const fn new(a: Vec2, b: Vec2) -> Segment {
        Segment { a, b }
    }

    /// Length.
    pub(crate) fn length(&self) -> f64 {
        self.a.dist(self.b)
    }

    /// The point of the segment nearest to `p`.
    pub(crate) fn closest_point(&self, p: Vec2) -> Vec2 {
        let ab = self.b - self.a;
        let l2 = ab.norm_sq();
        if l2 <= 0.0 {
            return self.a;
        }
        let t = ((p - self.a).dot(ab) / l2).clamp(0.0, 1.0);
        self.a + ab * t
    }

    /// Distance from `p` to the segment.
    pub(crate) fn distance_to(&self, p: Vec2) -> f64 {
        self.distance_sq_to(p).sqrt()
    }

    /// Squared distance from `p` to the segment.
    pub(crate) fn distance_sq_to(&self, p: Vec2) -> f64 {
        (self.closest_point(p) - p).norm_sq()
    }

    /// Distance `t ≥ 0` along the ray `origin + t·dir` (`dir` need not be
    /// unit; `t` is then in units of `|dir|`) at which it meets the segment,
    /// or `None`. A ray parallel to the segment never hits it (its ends are
    /// hit through the neighbouring edges of a polygon).
    pub(crate) fn ray_hit(&self, origin: Vec2, dir: Vec2) -> Option<f64> {
        let s = self.b - self.a;
        let denom = dir.cross(s);
        if denom.abs() < 1e-15 {
            return None;
        }
        let ao = self.a - origin;
        let t = ao.cross(s) / denom;
        let u = ao.cross(dir) / denom;
        if t >= 0.0 && (-1e-12..=1.0 + 1e-12).contains(&u) {
            Some(t)
        } else {
            None
        }
    }

    /// Whether two segments share at least one point (touching counts).
    pub(crate) fn intersects(&self, o: &Segment) -> bool {
        let d1 = orient(o.a, o.b, self.a);
        let d2 = orient(o.a, o.b, self.b);
        let d3 = orient(self.a, self.b, o.a);
        let d4 = orient(self.a, self.b, o.b);
        if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
            && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
        {
            return true;
        }
        (d1 == 0.0 && on_segment(o.a, o.b, self.a))
            || (d2 == 0.0 && on_segment(o.a, o.b, self.b))
            || (d3 == 0.0 && on_segment(self.a, self.b, o.a))
            || (d4 == 0.0 && on_segment(self.a, self.b, o.b))
    }

    /// Distance between two segments (0 when they intersect).
    pub(crate) fn distance_to_segment(&self, o: &Segment) -> f64 {
        if self.intersects(o) {
            return 0.0;
        }
        self.distance_to(o.a)
            .min(self.distance_to(o.b))
            .min(o.distance_to(self.a))
            .min(o.distance_to(self.b))
    }
}

fn orient(a: Vec2, b: Vec2, c: Vec2) -> f64 {
    (b - a).cross(c - a)
}

fn on_segment(a: Vec2, b: Vec2, p: Vec2) -> bool {
    p.x >= a.x.min(b.x) && p.x <= a.x.max(b.x) && p.y >= a.y.min(b.y) && p.y <= a.y.max(b.y)
}

/// A simple polygon, stored counter-clockwise.
#[derive(Debug, Clone, PartialEq)]
pub struct Polygon {
    vertices: Vec<Vec2>,
    center: Vec2,
    radius: f64,
    /// Unit outward edge normals when the polygon is convex, else empty.
    normals: Vec<Vec2>,
}

impl Polygon {
    /// Builds a polygon from its vertices in either winding; checks that it
    /// is simple, finite, of non-zero area and at most
    /// [`MAX_POLYGON_VERTICES`] vertices.
    pub(crate) fn new(mut vertices: Vec<Vec2>) -> Result<Polygon, SimError> {
        let n = vertices.len();
        if !(3..=MAX_POLYGON_VERTICES).contains(&n) {
            return Err(SimError::Geometry(format!(
                "a polygon needs 3 to {MAX_POLYGON_VERTICES} vertices, got {n}"
            )));
        }
        if let Some(v) = vertices.iter().find(|v| !v.is_finite()) {
            return Err(SimError::Geometry(format!(
                "polygon vertex is not finite: ({}, {})",
                v.x, v.y
            )));
        }
        let area = signed_area(&vertices);
        if area.abs() < 1e-9 {
            return Err(SimError::Geometry("polygon has zero area".into()));
        }
        if area < 0.0 {
            vertices.reverse();
        }
        for i in 0..n {
            let ei = Segment::new(vertices[i], vertices[(i + 1) % n]);
            if ei.length() < EPS_M {
                return Err(SimError::Geometry(format!(
                    "polygon has a repeated vertex at ({}, {})",
                    ei.a.x, ei.a.y
                )));
            }
            for j in (i + 1)..n {
                let adjacent = j == i + 1 || (i == 0 && j == n - 1);
                let ej = Segment::new(vertices[j], vertices[(j + 1) % n]);
                if adjacent {
                    // Neighbours share a vertex; they must not fold back.
                    let (p, q, r) = if j == i + 1 {
                        (ei.a, ei.b, ej.b)
                    } else {
                        (ej.a, ej.b, ei.b)
                    };
                    let folded = orient(p, q, r).abs() < 1e-12 && (q - p).dot(r - q) < 0.0;
                    if folded {
                        return Err(SimError::Geometry(format!(
                            "polygon folds back on itself at ({}, {})",
                            q.x, q.y
                        )));
                    }
                } else if ei.intersects(&ej) {
                    return Err(SimError::Geometry(format!(
                        "polygon is not simple: edges {i} and {j} cross"
                    )));
                }
            }
        }
        let inv = 1.0 / n as f64;
        let center = vertices.iter().fold(Vec2::ZERO, |a, &v| a + v) * inv;
        let radius = vertices.iter().map(|v| v.dist(center)).fold(0.0, f64::max);
        let convex = (0..n).all(|i| {
            orient(
                vertices[(i + n - 1) % n],
                vertices[i],
                vertices[(i + 1) % n],
            ) >= 0.0
        });
        let normals = if convex {
            (0..n)
                .map(|i| {
                    let d = vertices[(i + 1) % n] - vertices[i];
                    Vec2::new(d.y, -d.x) * (1.0 / d.norm())
                })
                .collect()
        } else {
            Vec::new()
        };
        Ok(Polygon {
            vertices,
            center,
            radius,
            normals,
        })
    }

    /// An axis-aligned rectangle `[x0, x1] × [y0, y1]`.
    pub(crate) fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Result<Polygon, SimError> {
        Polygon::new(vec![
            Vec2::new(x0, y0),
            Vec2::new(x1, y0),
            Vec2::new(x1, y1),
            Vec2::new(x0, y1),
        ])
    }

    /// A rectangle of `size` (length along its own x, depth along its own
    /// y) centred at `center` and rotated by `angle_rad`.
    pub(crate) fn oriented_rect(
        center: Vec2,
        size: [f64; 2],
        angle_rad: f64,
    ) -> Result<Polygon, SimError> {
        let (hx, hy) = (size[0] / 2.0, size[1] / 2.0);
        let corners = [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)];
        Polygon::new(
            corners
                .iter()
                .map(|&(x, y)| center + Vec2::new(x, y).rotated(angle_rad))
                .collect(),
        )
    }

    /// The vertices, counter-clockwise.
    pub fn vertices(&self) -> &[Vec2] {
        &self.vertices
    }

    /// Number of vertices (= number of edges).
    pub(crate) fn len(&self) -> usize {
        self.vertices.len()
    }

    /// Edge `i`, from vertex `i` to vertex `i + 1`.
    pub(crate) fn edge(&self, i: usize) -> Segment {
        let n = self.vertices.len();
        Segment::new(self.vertices[i % n], self.vertices[(i + 1) % n])
    }

    /// The edges in order.
    pub(crate) fn edges(&self) -> impl Iterator<Item = Segment> + '_ {
        (0..self.vertices.len()).map(move |i| self.edge(i))
    }

    /// Centre of the bounding circle (the vertex centroid).
    pub(crate) fn bound_center(&self) -> Vec2 {
        self.center
    }

    /// Radius of the bounding circle around [`Polygon::bound_center`].
    pub(crate) fn bound_radius(&self) -> f64 {
        self.radius
    }

    /// Area (positive).
    pub fn area(&self) -> f64 {
        signed_area(&self.vertices)
    }

    /// Whether vertex `i` is convex (interior angle below 180°).
    pub(crate) fn is_convex_vertex(&self, i: usize) -> bool {
        let n = self.vertices.len();
        let prev = self.vertices[(i + n - 1) % n];
        let next = self.vertices[(i + 1) % n];
        orient(prev, self.vertices[i], next) > 0.0
    }

    /// Whether no vertex is reflex.
    pub(crate) fn is_convex(&self) -> bool {
        !self.normals.is_empty()
    }

    /// Even–odd point-in-polygon (points on the boundary may go either way).
    pub(crate) fn contains(&self, p: Vec2) -> bool {
        let mut inside = false;
        let n = self.vertices.len();
        let mut j = n - 1;
        for i in 0..n {
            let (a, b) = (self.vertices[i], self.vertices[j]);
            if (a.y > p.y) != (b.y > p.y) {
                let x = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
                if p.x < x {
                    inside = !inside;
                }
            }
            j = i;
        }
        inside
    }

    /// Distance from `p` to the polygon's boundary.
    pub(crate) fn boundary_distance(&self, p: Vec2) -> f64 {
        self.edges()
            .map(|e| e.distance_sq_to(p))
            .fold(f64::INFINITY, f64::min)
            .sqrt()
    }

    /// Signed distance: negative inside, positive outside.
    pub(crate) fn signed_distance(&self, p: Vec2) -> f64 {
        let d = self.boundary_distance(p);
        if self.contains(p) { -d } else { d }
    }

    /// Nearest boundary hit `t ∈ [0, max_t]` along `origin + t·dir`.
    pub(crate) fn ray_cast(&self, origin: Vec2, dir: Vec2, max_t: f64) -> Option<f64> {
        let mut best: Option<f64> = None;
        for e in self.edges() {
            if let Some(t) = e.ray_hit(origin, dir) {
                if t <= max_t && best.is_none_or(|b| t < b) {
                    best = Some(t);
                }
            }
        }
        best
    }

    /// Whether the segment `a → b` runs through the polygon's interior
    /// (`inside = true`) or through its exterior (`inside = false`) for a
    /// stretch longer than a point. Touching a vertex or running along an
    /// edge counts as neither.
    ///
    /// Convex polygons take a fast path (Cyrus–Beck clipping against the
    /// polygon shrunk by [`EPS_M`]; a convex region is left only through an
    /// end outside it) that agrees with the general one.
    pub(crate) fn segment_enters(&self, a: Vec2, b: Vec2, inside: bool) -> bool {
        if !self.is_convex() {
            return self.segment_enters_general(a, b, inside);
        }
        if !inside {
            let out = |p: Vec2| !self.contains(p) && self.boundary_distance(p) > EPS_M;
            return out(a) || out(b);
        }
        let r = b - a;
        let len = r.norm();
        if len <= 0.0 {
            return false;
        }
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for (i, &n) in self.normals.iter().enumerate() {
            // Inside by EPS: n·(a + t r − v_i) ≤ −EPS.
            let c = n.dot(a - self.vertices[i]) + EPS_M;
            let k = n.dot(r);
            if k.abs() < 1e-15 {
                if c > 0.0 {
                    return false;
                }
            } else if k > 0.0 {
                t1 = t1.min(-c / k);
            } else {
                t0 = t0.max(-c / k);
            }
            if (t1 - t0) * len <= EPS_M {
                return false;
            }
        }
        true
    }

    /// [`Polygon::segment_enters`] for any simple polygon: splits the
    /// segment where it meets the boundary and tests each piece's midpoint.
    pub(crate) fn segment_enters_general(&self, a: Vec2, b: Vec2, inside: bool) -> bool {
        let mut ts = [0.0f64; 2 * MAX_POLYGON_VERTICES + 2];
        let mut n = 0;
        ts[n] = 0.0;
        n += 1;
        ts[n] = 1.0;
        n += 1;
        let r = b - a;
        let rr = r.norm_sq();
        if rr <= 0.0 {
            return false;
        }
        for e in self.edges() {
            let s = e.b - e.a;
            let denom = r.cross(s);
            let ca = e.a - a;
            if denom.abs() > 1e-14 * (rr.sqrt() * s.norm()).max(1e-300) {
                let t = ca.cross(s) / denom;
                let u = ca.cross(r) / denom;
                if (-1e-9..=1.0 + 1e-9).contains(&u) && t > 0.0 && t < 1.0 {
                    ts[n] = t;
                    n += 1;
                }
            } else if ca.cross(r).abs() <= 1e-12 * rr.sqrt().max(1.0) {
                // Collinear: the overlap's ends split the segment.
                for p in [e.a, e.b] {
                    let t = (p - a).dot(r) / rr;
                    if t > 0.0 && t < 1.0 {
                        ts[n] = t;
                        n += 1;
                    }
                }
            }
        }
        let ts = &mut ts[..n];
        ts.sort_unstable_by(f64::total_cmp);
        let len = rr.sqrt();
        for w in ts.windows(2) {
            if (w[1] - w[0]) * len <= EPS_M {
                continue;
            }
            let m = a + r * (0.5 * (w[0] + w[1]));
            if self.contains(m) == inside && self.boundary_distance(m) > EPS_M {
                return true;
            }
        }
        false
    }
}

fn signed_area(v: &[Vec2]) -> f64 {
    let n = v.len();
    (0..n).map(|i| v[i].cross(v[(i + 1) % n])).sum::<f64>() / 2.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn unit_square() -> Polygon {
        Polygon::rect(0.0, 0.0, 1.0, 1.0).unwrap()
    }

    #[test]
    fn vector_ops() {
        let a = Vec2::new(3.0, 4.0);
        assert_eq!(a.norm(), 5.0);
        assert_eq!(a.dot(Vec2::new(1.0, 0.0)), 3.0);
        assert_eq!(Vec2::new(1.0, 0.0).cross(Vec2::new(0.0, 1.0)), 1.0);
        let r = Vec2::new(1.0, 0.0).rotated(FRAC_PI_2);
        assert!((r.x).abs() < 1e-15 && (r.y - 1.0).abs() < 1e-15);
        assert_eq!(Vec2::new(1.0, 2.0).perp(), Vec2::new(-2.0, 1.0));
        assert!((Vec2::from_angle(PI / 4.0).angle() - PI / 4.0).abs() < 1e-15);
    }

    #[test]
    fn segment_distance_and_ray() {
        let s = Segment::new(Vec2::new(0.0, 0.0), Vec2::new(2.0, 0.0));
        assert_eq!(s.distance_to(Vec2::new(1.0, 3.0)), 3.0);
        assert_eq!(s.distance_to(Vec2::new(5.0, 4.0)), 5.0);
        // A ray from (1, 2) straight down hits at t = 2.
        assert_eq!(
            s.ray_hit(Vec2::new(1.0, 2.0), Vec2::new(0.0, -1.0)),
            Some(2.0)
        );
        // Pointing away: no hit.
        assert_eq!(s.ray_hit(Vec2::new(1.0, 2.0), Vec2::new(0.0, 1.0)), None);
        // Passing beyond the end: no hit.
        assert_eq!(s.ray_hit(Vec2::new(3.0, 2.0), Vec2::new(0.0, -1.0)), None);
        // Oblique 45° ray from (0, 1): hits (1, 0) at t = √2 for a unit dir.
        let d = Vec2::new(1.0, -1.0) * (1.0 / 2f64.sqrt());
        let t = s.ray_hit(Vec2::new(0.0, 1.0), d).unwrap();
        assert!((t - 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn segment_intersections() {
        let a = Segment::new(Vec2::new(0.0, 0.0), Vec2::new(2.0, 2.0));
        let b = Segment::new(Vec2::new(0.0, 2.0), Vec2::new(2.0, 0.0));
        let c = Segment::new(Vec2::new(3.0, 0.0), Vec2::new(4.0, 0.0));
        let touch = Segment::new(Vec2::new(2.0, 2.0), Vec2::new(3.0, 5.0));
        assert!(a.intersects(&b));
        assert!(!a.intersects(&c));
        assert!(a.intersects(&touch));
        assert_eq!(a.distance_to_segment(&b), 0.0);
        // Nearest points: b's end (2, 0) and c's start (3, 0).
        assert!((b.distance_to_segment(&c) - 1.0).abs() < 1e-12);
        let d = Segment::new(Vec2::new(2.0, 1.0), Vec2::new(3.0, 0.0));
        assert!((a.distance_to_segment(&d) - 1.0 / 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn polygon_is_normalised_ccw_and_validated() {
        let cw = Polygon::new(vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(0.0, 1.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(1.0, 0.0),
        ])
        .unwrap();
        assert!((cw.area() - 1.0).abs() < 1e-12);
        let bowtie = Polygon::new(vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(0.0, 1.0),
        ]);
        assert!(bowtie.is_err());
        assert!(Polygon::new(vec![Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0)]).is_err());
        let flat = Polygon::new(vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(2.0, 0.0),
        ]);
        assert!(flat.is_err());
        let nan = Polygon::new(vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(f64::NAN, 0.0),
            Vec2::new(0.0, 1.0),
        ]);
        assert!(nan.unwrap_err().to_string().contains("not finite"));
        let spike = Polygon::new(vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(2.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 1.0),
        ]);
        assert!(spike.is_err());
    }

    #[test]
    fn contains_and_distances() {
        let sq = unit_square();
        assert!(sq.contains(Vec2::new(0.5, 0.5)));
        assert!(!sq.contains(Vec2::new(1.5, 0.5)));
        assert!((sq.boundary_distance(Vec2::new(0.5, 0.2)) - 0.2).abs() < 1e-12);
        assert!((sq.signed_distance(Vec2::new(0.5, 0.2)) + 0.2).abs() < 1e-12);
        // Outside near a corner: Euclidean distance to the corner.
        assert!((sq.signed_distance(Vec2::new(2.0, 2.0)) - 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn ray_cast_hits_nearest_face() {
        let sq = Polygon::rect(2.0, -1.0, 3.0, 1.0).unwrap();
        let t = sq.ray_cast(Vec2::ZERO, Vec2::new(1.0, 0.0), 10.0).unwrap();
        assert!((t - 2.0).abs() < 1e-12);
        // Out of range.
        assert!(sq.ray_cast(Vec2::ZERO, Vec2::new(1.0, 0.0), 1.5).is_none());
        // Missing above.
        assert!(sq.ray_cast(Vec2::ZERO, Vec2::new(0.0, 1.0), 10.0).is_none());
        // From inside: the far wall.
        let t = sq
            .ray_cast(Vec2::new(2.5, 0.0), Vec2::new(1.0, 0.0), 10.0)
            .unwrap();
        assert!((t - 0.5).abs() < 1e-12);
        // Aimed exactly at a corner (2, 1) from (0, -1): 45°, t = 2√2.
        let d = Vec2::new(1.0, 1.0) * (1.0 / 2f64.sqrt());
        let t = sq.ray_cast(Vec2::new(0.0, -1.0), d, 10.0).unwrap();
        assert!((t - 2.0 * 2f64.sqrt()).abs() < 1e-9);
    }

    #[test]
    fn segment_enters_interior_but_not_by_touching() {
        let sq = unit_square();
        let p = |x, y| Vec2::new(x, y);
        // Straight through.
        assert!(sq.segment_enters(p(-1.0, 0.5), p(2.0, 0.5), true));
        // Clear miss.
        assert!(!sq.segment_enters(p(-1.0, 1.5), p(2.0, 1.5), true));
        // Grazing along the top edge.
        assert!(!sq.segment_enters(p(-1.0, 1.0), p(2.0, 1.0), true));
        // Touching the corner (1, 1) only.
        assert!(!sq.segment_enters(p(0.0, 2.0), p(2.0, 0.0), true));
        // Vertex to vertex along an edge, and vertex to vertex across.
        assert!(!sq.segment_enters(p(0.0, 0.0), p(1.0, 0.0), true));
        assert!(sq.segment_enters(p(0.0, 0.0), p(1.0, 1.0), true));
        // From a vertex out into the open.
        assert!(!sq.segment_enters(p(1.0, 1.0), p(3.0, 2.0), true));
        // Exterior test: a segment inside never leaves; one that crosses does.
        assert!(!sq.segment_enters(p(0.2, 0.2), p(0.8, 0.9), false));
        assert!(sq.segment_enters(p(0.2, 0.2), p(1.8, 0.9), false));
        // Ending exactly on the boundary from inside does not leave.
        assert!(!sq.segment_enters(p(0.5, 0.5), p(1.0, 0.5), false));
    }

    #[test]
    fn segment_enters_concave_polygon_notch() {
        // A U shape opening upwards: the notch is x in (1, 2), y in (1, 3).
        let u = Polygon::new(vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(3.0, 0.0),
            Vec2::new(3.0, 3.0),
            Vec2::new(2.0, 3.0),
            Vec2::new(2.0, 1.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(1.0, 3.0),
            Vec2::new(0.0, 3.0),
        ])
        .unwrap();
        assert!(!u.is_convex_vertex(4));
        assert!(!u.is_convex());
        assert!(unit_square().is_convex());
        assert!(u.is_convex_vertex(0));
        // Down into the notch: no interior crossed.
        assert!(!u.segment_enters(Vec2::new(1.5, 4.0), Vec2::new(1.5, 1.5), true));
        // Across both prongs.
        assert!(u.segment_enters(Vec2::new(-1.0, 2.0), Vec2::new(4.0, 2.0), true));
    }

    proptest::proptest! {
        #[test]
        fn convex_fast_path_agrees_with_the_general_test(
            cx in -2.0f64..2.0, cy in -2.0f64..2.0, w in 0.05f64..2.0, h in 0.05f64..2.0,
            angle in -4.0f64..4.0,
            ax in -3.0f64..3.0, ay in -3.0f64..3.0, bx in -3.0f64..3.0, by in -3.0f64..3.0,
            from_vertex in 0usize..6, to_vertex in 0usize..6, inside in proptest::bool::ANY,
        ) {
            let p = Polygon::oriented_rect(Vec2::new(cx, cy), [w, h], angle).unwrap();
            proptest::prop_assert!(p.is_convex());
            // Ends are random points or (for indices < 4) the polygon's vertices.
            let pick = |i: usize, q: Vec2| if i < 4 { p.vertices()[i] } else { q };
            let a = pick(from_vertex, Vec2::new(ax, ay));
            let b = pick(to_vertex, Vec2::new(bx, by));
            proptest::prop_assert_eq!(
                p.segment_enters(a, b, inside),
                p.segment_enters_general(a, b, inside),
                "{:?} -> {:?} inside={}", a, b, inside
            );
        }
    }
}
