//! Sound propagation paths from the speaker to one microphone.
//!
//! Purpose: for a microphone position, list the ways the speaker's sound
//! arrives — as (path length, gain) taps — so the acoustics module can turn
//! each into a fractionally delayed, scaled copy of the source signal. The
//! taps are recomputed every audio block, so [`SoundPaths::compute`] is cheap
//! and allocation-free.
//!
//! Model:
//! - **Direct path** when no sound-blocking thing (a wall, a high obstacle)
//!   lies on the straight line. Gain `1/r` (amplitude relative to 1 m).
//! - **Diffracted paths** when the direct line is blocked: the shortest path
//!   around the blockers bends only at their convex vertices (and the room's
//!   reflex corners), so the shortest path to the microphone is
//!   `min_v dist_S(v) + |v M|` over the nodes `v` it can see, where `dist_S`
//!   is the geodesic distance from the speaker over the visibility graph of
//!   the nodes (Dijkstra, computed once: the speaker does not move). One tap
//!   per side of the line speaker→microphone (the way round the left end and
//!   the way round the right end of a wall), each attenuated by Maekawa's
//!   barrier formula as Kurze and Anderson's fit writes it:
//!   `ΔL = 10·log10(3 + 20·N)` dB, `N = 2δ/λ`, where the excess path
//!   `δ = (path length) − (direct distance)` and `λ = c / f` at one
//!   representative frequency `f` ([`PathParams::diffraction_freq_hz`],
//!   default 1 kHz for broadband noise), capped at
//!   [`PathParams::max_diffraction_loss_db`] (25 dB, the practical limit of
//!   thin barriers). The gain is `10^(−ΔL/20) / d` with `d` the direct
//!   distance (Maekawa's loss is relative to the free field at the
//!   receiver); the delay follows the bent path. Each tap also carries `δ`
//!   so a caller may apply a per-band (frequency-dependent) loss instead.
//! - **Near the shadow boundary on the lit side** the same formula with a
//!   negative `N` (the excess via the nearest diffracting corner, counted
//!   negative) attenuates the direct path by 0…4.8 dB for `−0.1 < N < 0`, so
//!   the level is continuous where the microphone crosses into the shadow.
//! - **Wall reflections** (optional) up to image order
//!   [`PathParams::max_order`] (1 by default): the images of the speaker
//!   in the walls, an order-`k` image being the mirror of an order-`k − 1`
//!   image in a wall other than its last. For a microphone the path is
//!   traced back from it through the images: each reflection point must lie
//!   on its wall segment and every leg must be clear of sound blockers.
//!   Gain `Π β_w / (image distance)` with `β_w` the pressure reflection
//!   coefficient of each wall met (one for all walls, or one per wall).
//!   Reflected paths are not diffracted. The number of images is bounded
//!   by the taps a block may render ([`MAX_IMAGES`], the simulator's time
//!   budget): `W·(W − 1)^(k−1)` of order `k` in a room of `W` walls, so a
//!   rectangle allows order 2 and a hexagon order 1. The reverberation
//!   beyond `max_order` is the diffuse tail of [`crate::acoustics::diffuse`],
//!   added by the microphone synthesis.
//!
//! Invariants: at most [`MAX_TAPS`] taps; every tap's length is at least the
//! direct distance; no tap's path runs through a high obstacle or a wall;
//! [`SoundPaths::compute`] does not allocate.

use super::geometry::{Polygon, Vec2};
use super::world::{Medium, ObstacleKind, World};
use super::{SimError, check_range};

/// Most taps one microphone gets: two diffracted paths plus one per image
/// source.
pub(crate) const MAX_TAPS: usize = 24;

/// Most image sources (all orders): the taps a block may render beside the
/// direct or two diffracted paths.
pub(crate) const MAX_IMAGES: usize = MAX_TAPS - 2;

/// Highest image order.
pub(crate) const MAX_ORDER: usize = 4;

/// How a tap's sound travelled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TapKind {
    /// Straight from the speaker.
    Direct,
    /// Around the corners of high obstacles (or room corners).
    Diffracted,
    /// Reflected by the walls, last by wall `wall` (edge index of the room
    /// polygon), `order` times in all.
    Reflected {
        /// The room polygon's edge number of the last reflection.
        wall: usize,
        /// Reflections on the way.
        order: usize,
    },
}

/// One propagation path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tap {
    /// Path length, m (delay = length / speed of sound).
    pub length_m: f64,
    /// Pressure amplitude relative to the speaker's amplitude at 1 m.
    pub gain: f64,
    /// Direct, diffracted or reflected.
    pub kind: TapKind,
    /// Signed excess path `δ` used for the diffraction loss, m: positive in
    /// the shadow (diffracted taps), negative for a direct path grazing a
    /// corner, 0 when no diffraction applies.
    pub excess_m: f64,
}

impl Tap {
    const EMPTY: Tap = Tap {
        length_m: 0.0,
        gain: 0.0,
        kind: TapKind::Direct,
        excess_m: 0.0,
    };
}

/// A fixed-capacity list of taps (no allocation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TapList {
    taps: [Tap; MAX_TAPS],
    len: usize,
}

impl Default for TapList {
    fn default() -> Self {
        TapList::new()
    }
}

impl TapList {
    /// An empty list.
    pub const fn new() -> TapList {
        TapList {
            taps: [Tap::EMPTY; MAX_TAPS],
            len: 0,
        }
    }

    #[cfg(test)]
    /// A list of the first [`MAX_TAPS`] of `taps` (for tests and tools).
    pub(crate) fn from_slice(taps: &[Tap]) -> TapList {
        let mut l = TapList::new();
        for &t in taps {
            l.push(t);
        }
        l
    }

    /// The taps.
    pub fn as_slice(&self) -> &[Tap] {
        &self.taps[..self.len]
    }

    #[cfg(test)]
    /// Number of taps.
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    #[cfg(test)]
    /// No taps (the microphone hears nothing).
    pub(crate) fn is_empty(&self) -> bool {
        self.len == 0
    }

    fn clear(&mut self) {
        self.len = 0;
    }

    fn push(&mut self, t: Tap) {
        if self.len < MAX_TAPS {
            self.taps[self.len] = t;
            self.len += 1;
        }
    }
}

/// Parameters of the propagation model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathParams {
    /// Speed of sound, m/s (343 at 20 °C).
    pub speed_of_sound_mps: f64,
    /// Frequency at which Maekawa's loss is evaluated, Hz.
    pub diffraction_freq_hz: f64,
    /// Cap on the diffraction loss, dB.
    pub max_diffraction_loss_db: f64,
    /// Emit the diffracted path around each side (true) or only the
    /// shortest (false).
    pub both_sides: bool,
    /// Add wall reflections.
    pub reflections: bool,
    /// Highest image order of the reflections (1: first order).
    pub max_order: usize,
    /// Pressure reflection coefficient of the walls, `√(1 − α)`: 0.7 for
    /// an absorption α ≈ 0.5.
    pub wall_reflection_coefficient: f64,
    /// Distances below this count as this in `1/r`, m (keeps the gain
    /// finite at the source).
    pub min_distance_m: f64,
}

impl Default for PathParams {
    fn default() -> Self {
        PathParams {
            speed_of_sound_mps: 343.0,
            diffraction_freq_hz: 1000.0,
            max_diffraction_loss_db: 25.0,
            both_sides: true,
            reflections: false,
            max_order: 1,
            wall_reflection_coefficient: 0.7,
            min_distance_m: 0.1,
        }
    }
}

/// Fresnel number `N = 2δ/λ` of an excess path `δ` (signed).
pub(crate) fn fresnel_number(excess_m: f64, wavelength_m: f64) -> f64 {
    2.0 * excess_m / wavelength_m
}

/// Maekawa's barrier attenuation, dB, for a Fresnel number `n` (negative
/// on the lit side): `10·log10(3 + 20·n)` for `n > −0.1`, 0 below, capped at
/// `max_db`. Monotonic non-decreasing in `n`; 4.77 dB at `n = 0`.
pub(crate) fn maekawa_loss_db(n: f64, max_db: f64) -> f64 {
    if n.is_nan() {
        return max_db;
    }
    if n <= -0.1 {
        return 0.0;
    }
    (10.0 * (3.0 + 20.0 * n).log10()).clamp(0.0, max_db)
}

/// Sound paths from one fixed speaker through one world.
#[derive(Debug, Clone)]
pub struct SoundPaths {
    world: World,
    params: PathParams,
    wavelength_m: f64,
    source: Vec2,
    /// Diffraction nodes: convex corners of high obstacles, reflex room corners.
    nodes: Vec<Vec2>,
    /// Geodesic distance from the speaker to each node (∞: unreachable).
    node_dist: Vec<f64>,
    /// Whether the speaker sees the node directly.
    node_direct: Vec<bool>,
    /// The node before each on its shortest path from the speaker.
    node_prev: Vec<Option<usize>>,
    /// Image sources of every order up to `max_order`.
    images: Vec<Image>,
}

/// One image source: the walls met, in order from the speaker, and the
/// images after each of them (the last is the image itself).
#[derive(Debug, Clone, Copy)]
struct Image {
    walls: [usize; MAX_ORDER],
    chain: [Vec2; MAX_ORDER],
    order: usize,
    /// `Π β` of the walls met.
    beta: f64,
}

impl Image {
    fn position(&self) -> Vec2 {
        self.chain[self.order - 1]
    }
}

impl SoundPaths {
    /// Precomputes the visibility graph and the image sources, every wall
    /// reflecting with `params.wall_reflection_coefficient`. Allocates.
    pub fn new(world: &World, params: PathParams) -> Result<SoundPaths, SimError> {
        SoundPaths::with_walls(world, params, None)
    }

    /// As [`SoundPaths::new`], with one pressure reflection coefficient per
    /// room edge when `wall_betas` is given.
    pub(crate) fn with_walls(
        world: &World,
        params: PathParams,
        wall_betas: Option<&[f64]>,
    ) -> Result<SoundPaths, SimError> {
        check_range(
            "speed_of_sound_mps",
            params.speed_of_sound_mps,
            100.0,
            2000.0,
        )?;
        check_range(
            "diffraction_freq_hz",
            params.diffraction_freq_hz,
            1.0,
            100_000.0,
        )?;
        check_range(
            "max_diffraction_loss_db",
            params.max_diffraction_loss_db,
            0.0,
            200.0,
        )?;
        check_range(
            "wall_reflection_coefficient",
            params.wall_reflection_coefficient,
            0.0,
            1.0,
        )?;
        check_range("min_distance_m", params.min_distance_m, 1e-6, 10.0)?;
        let room = world.room();
        let walls = room.len();
        if params.reflections {
            image_budget(walls, params.max_order).map_err(|message| SimError::Parameter {
                name: "max_order",
                message,
            })?;
        }
        let mut betas = vec![params.wall_reflection_coefficient; walls];
        if let Some(b) = wall_betas {
            if b.len() != walls {
                return Err(SimError::Parameter {
                    name: "wall_betas",
                    message: format!("{} coefficients for {walls} walls", b.len()),
                });
            }
            for &x in b {
                check_range("wall_betas", x, 0.0, 1.0)?;
            }
            betas.copy_from_slice(b);
        }
        let source = world.speaker().position;
        let mut nodes = Vec::new();
        for o in world.obstacles() {
            if o.kind != ObstacleKind::High {
                continue;
            }
            for i in 0..o.polygon.len() {
                if o.polygon.is_convex_vertex(i) {
                    nodes.push(o.polygon.vertices()[i]);
                }
            }
        }
        for i in 0..room.len() {
            if !room.is_convex_vertex(i) {
                nodes.push(room.vertices()[i]);
            }
        }
        let (node_dist, node_direct, node_prev) = geodesic_from(world, source, &nodes);
        let images = if params.reflections {
            images_of(source, room, &betas, params.max_order)
        } else {
            Vec::new()
        };
        Ok(SoundPaths {
            world: world.clone(),
            params,
            wavelength_m: params.speed_of_sound_mps / params.diffraction_freq_hz,
            source,
            nodes,
            node_dist,
            node_direct,
            node_prev,
            images,
        })
    }

    /// The parameters.
    pub(crate) fn params(&self) -> &PathParams {
        &self.params
    }

    /// The diffraction nodes (for plots and tests).
    pub fn nodes(&self) -> &[Vec2] {
        &self.nodes
    }

    /// The taps for a microphone at `mic` (world frame) into `out`. A
    /// microphone outside the room or inside a high obstacle, or a
    /// non-finite position, hears nothing (empty list).
    pub(crate) fn compute(&self, mic: Vec2, out: &mut TapList) {
        out.clear();
        let w = &self.world;
        if !mic.is_finite() || !w.room().contains(mic) {
            return;
        }
        if w.obstacles()
            .iter()
            .any(|o| o.kind.blocks(Medium::Sound) && o.polygon.contains(mic))
        {
            return;
        }
        let s = self.source;
        let direct_m = s.dist(mic);
        let d_gain = 1.0 / direct_m.max(self.params.min_distance_m);
        let max_db = self.params.max_diffraction_loss_db;
        if w.line_of_sight(s, mic, Medium::Sound) {
            // Lit side: grazing a corner attenuates a little (N in (−0.1, 0)).
            let lit_limit_m = 0.05 * self.wavelength_m;
            let mut graze = f64::INFINITY;
            for (i, &v) in self.nodes.iter().enumerate() {
                if !self.node_direct[i] {
                    continue;
                }
                let excess = s.dist(v) + v.dist(mic) - direct_m;
                if excess < lit_limit_m && excess < graze && w.line_of_sight(v, mic, Medium::Sound)
                {
                    graze = excess;
                }
            }
            let excess_m = if graze.is_finite() { -graze } else { 0.0 };
            let loss = maekawa_loss_db(fresnel_number(excess_m, self.wavelength_m), max_db);
            let gain = if graze.is_finite() {
                d_gain * db_to_amplitude(-loss)
            } else {
                d_gain
            };
            out.push(Tap {
                length_m: direct_m,
                gain,
                kind: TapKind::Direct,
                excess_m,
            });
        } else {
            // Shadow: shortest path whose last bend is on each side of S→M.
            let best = self.best_last_nodes(mic).map(|(d, _)| d);
            let (first, second) = if best[0] <= best[1] {
                (best[0], best[1])
            } else {
                (best[1], best[0])
            };
            let sides = if self.params.both_sides { 2 } else { 1 };
            for &total in [first, second].iter().take(sides) {
                if !total.is_finite() {
                    continue;
                }
                let excess_m = (total - direct_m).max(0.0);
                let loss = maekawa_loss_db(fresnel_number(excess_m, self.wavelength_m), max_db);
                out.push(Tap {
                    length_m: total,
                    gain: d_gain * db_to_amplitude(-loss),
                    kind: TapKind::Diffracted,
                    excess_m,
                });
            }
        }
        if self.params.reflections {
            self.reflections(mic, out);
        }
    }

    /// Per side of the line speaker→`mic`, the shortest diffracted path
    /// length and its last node (∞ and `None` when there is none).
    fn best_last_nodes(&self, mic: Vec2) -> [(f64, Option<usize>); 2] {
        let s = self.source;
        let axis = mic - s;
        let mut best = [(f64::INFINITY, None); 2];
        for (i, &v) in self.nodes.iter().enumerate() {
            let side = usize::from(axis.cross(v - s) < 0.0);
            let total = self.node_dist[i] + v.dist(mic);
            if total < best[side].0 && self.world.line_of_sight(v, mic, Medium::Sound) {
                best[side] = (total, Some(i));
            }
        }
        best
    }

    /// The points of the shortest way the sound takes to `mic`: speaker,
    /// the corners it bends round, `mic`; just the two ends when the direct
    /// path is clear, empty when nothing reaches `mic`. For plots; allocates.
    pub fn route(&self, mic: Vec2) -> Vec<Vec2> {
        let s = self.source;
        if self.world.line_of_sight(s, mic, Medium::Sound) {
            return vec![s, mic];
        }
        let [a, b] = self.best_last_nodes(mic);
        let Some(mut k) = (if a.0 <= b.0 { a.1 } else { b.1 }) else {
            return Vec::new();
        };
        let mut pts = vec![mic, self.nodes[k]];
        while let Some(p) = self.node_prev[k] {
            pts.push(self.nodes[p]);
            k = p;
        }
        pts.push(s);
        pts.reverse();
        pts
    }

    /// Taps for both microphones (channel 0 = left) in one call.
    pub fn compute_pair(&self, mics: [Vec2; 2], out: &mut [TapList; 2]) {
        self.compute(mics[0], &mut out[0]);
        self.compute(mics[1], &mut out[1]);
    }

    fn reflections(&self, mic: Vec2, out: &mut TapList) {
        let w = &self.world;
        let room = w.room();
        let s = self.source;
        'images: for img in &self.images {
            // Trace back from the microphone: the leg towards image `j`
            // must cross wall `j` from the room's side (interior is to the
            // left of a counter-clockwise edge) and be clear.
            let mut q = mic;
            for j in (0..img.order).rev() {
                let e = room.edge(img.walls[j]);
                let along = e.b - e.a;
                if along.cross(q - e.a) <= 0.0 || (j == 0 && along.cross(s - e.a) <= 0.0) {
                    continue 'images;
                }
                let image = img.chain[j];
                let dir = q - image;
                let Some(t) = e.ray_hit(image, dir) else {
                    continue 'images;
                };
                if t > 1.0 {
                    continue 'images;
                }
                let p = image + dir * t;
                if !w.line_of_sight(p, q, Medium::Sound) {
                    continue 'images;
                }
                q = p;
            }
            if !w.line_of_sight(s, q, Medium::Sound) {
                continue;
            }
            let length_m = img.position().dist(mic);
            out.push(Tap {
                length_m,
                gain: img.beta / length_m.max(self.params.min_distance_m),
                kind: TapKind::Reflected {
                    wall: img.walls[img.order - 1],
                    order: img.order,
                },
                excess_m: 0.0,
            });
        }
    }
}

fn db_to_amplitude(db: f64) -> f64 {
    10f64.powf(db / 20.0)
}

/// Image sources of orders `1..=max_order` in the order they are listed:
/// by order, then by the walls met.
fn images_of(source: Vec2, room: &Polygon, betas: &[f64], max_order: usize) -> Vec<Image> {
    let mut out: Vec<Image> = (0..room.len())
        .map(|i| {
            let mut img = Image {
                walls: [0; MAX_ORDER],
                chain: [Vec2::new(0.0, 0.0); MAX_ORDER],
                order: 1,
                beta: betas[i],
            };
            img.walls[0] = i;
            img.chain[0] = mirror(source, room, i);
            img
        })
        .collect();
    let mut prev = out.clone();
    for order in 2..=max_order.min(MAX_ORDER) {
        let mut next = Vec::with_capacity(prev.len() * room.len());
        for parent in &prev {
            for (w, &beta) in betas.iter().enumerate() {
                if w == parent.walls[order - 2] {
                    continue;
                }
                let mut img = *parent;
                img.order = order;
                img.walls[order - 1] = w;
                img.chain[order - 1] = mirror(parent.position(), room, w);
                img.beta *= beta;
                next.push(img);
            }
        }
        out.extend_from_slice(&next);
        prev = next;
    }
    out
}

/// The longest path a tap of image order `max_order` can have in `room`, m:
/// a shortest path inside a simple polygon is at most half its perimeter,
/// and a path of `k` reflections has `k + 1` legs (plus 1 m of margin).
pub fn max_path_m(room: &Polygon, max_order: usize) -> f64 {
    let perimeter: f64 = room.edges().map(|e| e.length()).sum();
    perimeter * (max_order + 1) as f64 / 2.0 + 1.0
}

/// Whether the simulator renders image orders `1..=max_order` in a room of
/// `walls` walls: the order is 1 to [`MAX_ORDER`] and its
/// [`image_count`] at most [`MAX_IMAGES`] (the taps a block renders in its
/// time budget). The message says which limit is exceeded. The one place
/// the budget is checked.
pub(crate) fn image_budget(walls: usize, max_order: usize) -> Result<(), String> {
    if max_order == 0 || max_order > MAX_ORDER {
        return Err(format!(
            "order {max_order}: the simulator renders orders 1 to {MAX_ORDER}"
        ));
    }
    let count = image_count(walls, max_order);
    if count > MAX_IMAGES {
        return Err(format!(
            "order {max_order} in a room of {walls} walls gives {count} image sources; \
             the simulator renders at most {MAX_IMAGES} per block (its time budget)"
        ));
    }
    Ok(())
}

/// How many image sources orders `1..=max_order` give in a room of `walls`
/// walls: `Σ W·(W − 1)^(k−1)`.
pub(crate) fn image_count(walls: usize, max_order: usize) -> usize {
    let mut n = 0usize;
    let mut per = walls;
    for _ in 0..max_order {
        n = n.saturating_add(per);
        per = per.saturating_mul(walls.saturating_sub(1));
    }
    n
}

/// The mirror image of `p` in the line of the room's edge `i`.
fn mirror(p: Vec2, room: &Polygon, i: usize) -> Vec2 {
    let e = room.edge(i);
    let d = e.b - e.a;
    let foot = e.a + d * ((p - e.a).dot(d) / d.norm_sq());
    foot * 2.0 - p
}

/// Dijkstra from `source` over the visibility graph of `nodes`: distances,
/// direct visibility, predecessors.
fn geodesic_from(
    world: &World,
    source: Vec2,
    nodes: &[Vec2],
) -> (Vec<f64>, Vec<bool>, Vec<Option<usize>>) {
    let n = nodes.len();
    let direct: Vec<bool> = nodes
        .iter()
        .map(|&v| world.line_of_sight(source, v, Medium::Sound))
        .collect();
    let mut dist: Vec<f64> = nodes
        .iter()
        .zip(&direct)
        .map(|(&v, &d)| if d { source.dist(v) } else { f64::INFINITY })
        .collect();
    let mut done = vec![false; n];
    let mut prev = vec![None; n];
    for _ in 0..n {
        let mut u = None;
        for i in 0..n {
            if !done[i] && dist[i].is_finite() && u.is_none_or(|j: usize| dist[i] < dist[j]) {
                u = Some(i);
            }
        }
        let Some(u) = u else { break };
        done[u] = true;
        for v in 0..n {
            if done[v] {
                continue;
            }
            let cand = dist[u] + nodes[u].dist(nodes[v]);
            if cand < dist[v] && world.line_of_sight(nodes[u], nodes[v], Medium::Sound) {
                dist[v] = cand;
                prev[v] = Some(u);
            }
        }
    }
    (dist, direct, prev)
}

#[cfg(test)]
mod tests;
