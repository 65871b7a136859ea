//! A scenario's room acoustics beyond the direct sound: wall reflection
//! coefficients per wall, the image order, and the diffuse tail's RT60 and
//! energy, derived from `[acoustics]`.
//!
//! Purpose: one place that turns `rt60_s`, `wall_absorption`, `max_order`
//! and `room_height_m` into what [`super::paths`] and [`super::mics`] need,
//! and says which combinations are refused.
//!
//! Model (statistical room acoustics, Sabine): the 2-D room polygon of area
//! `A` and perimeter `P` stands `h` high, so `V = A·h` and
//! `S = P·h + 2·A`. With `rt60_s` the mean energy absorption is Sabine's,
//! `ᾱ = 24·ln10·V/(c·S·T60)`, for every wall; with `wall_absorption` (one
//! `α` per wall, in the order `room.walls_m` lists them, floor and ceiling
//! taking the length-weighted mean of the walls) the RT60 is Sabine's of
//! that mean; with both, the walls' images use their own `α` and the tail
//! decays at `rt60_s`. Each wall reflects with `β = √(1 − α)` up to image
//! order `max_order`; the tail carries the energy beyond it
//! ([`crate::acoustics::diffuse::late_energy`]). Floor and ceiling images
//! are not rendered: their energy is in the tail only.
//!
//! Refused, naming the key: `rt60_s` ≤ 0, or so short that `ᾱ` would exceed
//! 1, or so long that `ᾱ` would be below [`MIN_MEAN_ABSORPTION`] (no room
//! of ordinary materials is that live); an `α` outside [0, 1] or a list
//! whose length is not the number of walls; a `max_order` whose image count
//! exceeds what the simulator renders per block
//! ([`super::paths::MAX_IMAGES`]); a height outside 1–20 m; a
//! `wall_reflection_coefficient` other than its default beside them (it
//! would be silently unused).
//!
//! Invariants: [`RoomAcoustics::from_spec`] succeeds exactly when
//! `AcousticsSpec`'s validation (sim/scenario/validate.rs) reports
//! nothing.

use super::geometry::{Polygon, Vec2};
use super::paths::image_budget;
use super::scenario::AcousticsSpec;
use crate::acoustics::diffuse::{MAX_REACH_M, TailParams, late_energy};
use crate::acoustics::room::sabine;

/// The least mean absorption a plausible room has (bare concrete and
/// glass are about 0.02).
pub(crate) const MIN_MEAN_ABSORPTION: f64 = 0.01;

/// What the paths and the microphones need of a reverberant room.
#[derive(Debug, Clone, PartialEq)]
pub struct RoomAcoustics {
    /// Volume, m³.
    pub volume_m3: f64,
    /// Surface including floor and ceiling, m².
    pub surface_m2: f64,
    /// Reverberation time of the tail, s.
    pub rt60_s: f64,
    /// Mean energy absorption behind the tail.
    pub alpha_mean: f64,
    /// Pressure reflection coefficient per edge of the room polygon (in the
    /// polygon's counter-clockwise order).
    pub wall_betas: Vec<f64>,
    /// Highest image order rendered as taps.
    pub max_order: usize,
    /// Where the tail's plane waves are phased (the room's vertex
    /// centroid), m, and the farthest any point of the room is from it, m.
    pub tail_origin_m: [f64; 2],
    pub tail_reach_m: f64,
}

impl RoomAcoustics {
    /// The acoustics of `spec` in the room of `walls_m` (as written) /
    /// `room` (its polygon); `None` when neither `rt60_s` nor
    /// `wall_absorption` is set (the direct sound and first-order
    /// reflections only, as without reverberation). Errors name the key.
    pub(crate) fn from_spec(
        spec: &AcousticsSpec,
        walls_m: &[[f64; 2]],
        room: &Polygon,
    ) -> Result<Option<RoomAcoustics>, (&'static str, String)> {
        if spec.rt60_s.is_none() && spec.wall_absorption.is_none() {
            return Ok(None);
        }
        let default_beta = AcousticsSpec::default().wall_reflection_coefficient;
        if spec.wall_reflection_coefficient != default_beta {
            return Err((
                "acoustics.wall_reflection_coefficient",
                "is not used with rt60_s or wall_absorption (the walls reflect with \
                 √(1 − α)): remove it, or give the absorption per wall"
                    .to_string(),
            ));
        }
        let h = spec.room_height_m;
        if !(h.is_finite() && (1.0..=20.0).contains(&h)) {
            return Err((
                "acoustics.room_height_m",
                format!("must be in [1, 20] m, got {h}"),
            ));
        }
        let c = spec.speed_of_sound_mps;
        let reach = room.bound_radius();
        if reach > MAX_REACH_M {
            return Err((
                "room.walls_m",
                format!(
                    "a reverberant room must lie within {MAX_REACH_M} m of its centre \
                     (the diffuse tail's reach); this one reaches {reach:.1} m"
                ),
            ));
        }
        let area = room.area();
        let perimeter: f64 = room.edges().map(|e| e.length()).sum();
        let volume_m3 = area * h;
        let surface_m2 = perimeter * h + 2.0 * area;
        let n = room.len();
        let order = spec.max_order;
        image_budget(n, order).map_err(|m| ("acoustics.max_order", m))?;
        let mut betas = vec![0.0; n];
        let mut walls_alpha = None;
        if let Some(a) = &spec.wall_absorption {
            if a.len() != walls_m.len() {
                return Err((
                    "acoustics.wall_absorption",
                    format!("{} values for {} walls", a.len(), walls_m.len()),
                ));
            }
            if let Some(bad) = a
                .iter()
                .find(|x| !(x.is_finite() && (0.0..=1.0).contains(*x)))
            {
                return Err((
                    "acoustics.wall_absorption",
                    format!("{bad} is outside [0, 1]"),
                ));
            }
            let mut weighted = 0.0;
            for (j, e) in room.edges().enumerate() {
                let i = written_wall(walls_m, e.a, e.b).ok_or((
                    "acoustics.wall_absorption",
                    "a wall of the polygon matches no pair of room.walls_m".to_string(),
                ))?;
                betas[j] = (1.0 - a[i]).sqrt();
                weighted += a[i] * e.length();
            }
            walls_alpha = Some(weighted / perimeter);
        }
        let (rt60_s, alpha_mean) = match (spec.rt60_s, walls_alpha) {
            (Some(t), _) => {
                let least = sabine(volume_m3, surface_m2, 1.0, c);
                let most = sabine(volume_m3, surface_m2, MIN_MEAN_ABSORPTION, c);
                if !(t.is_finite() && t >= least && t <= most) {
                    return Err((
                        "acoustics.rt60_s",
                        format!(
                            "{t} s is not plausible for a room of {volume_m3:.0} m³ and \
                             {surface_m2:.0} m²: Sabine allows {least:.3} s (every surface \
                             absorbing) to {most:.1} s (mean absorption {MIN_MEAN_ABSORPTION})"
                        ),
                    ));
                }
                (t, sabine(volume_m3, surface_m2, t, c))
            }
            (None, Some(a)) => {
                if a < MIN_MEAN_ABSORPTION {
                    return Err((
                        "acoustics.wall_absorption",
                        format!(
                            "the mean absorption {a:.4} is below {MIN_MEAN_ABSORPTION}: \
                             no room of ordinary materials is that live"
                        ),
                    ));
                }
                (sabine(volume_m3, surface_m2, a, c), a)
            }
            (None, None) => unreachable!("checked above"),
        };
        if walls_alpha.is_none() {
            betas.fill((1.0 - alpha_mean).sqrt());
        }
        Ok(Some(RoomAcoustics {
            volume_m3,
            surface_m2,
            rt60_s,
            alpha_mean,
            wall_betas: betas,
            max_order: order,
            tail_origin_m: [room.bound_center().x, room.bound_center().y],
            tail_reach_m: reach,
        }))
    }

    /// Energy of the tail beyond `max_order` relative to the direct sound
    /// at 1 m, and its start after the emission, s.
    pub(crate) fn tail(&self, speed_of_sound_mps: f64) -> (f64, f64) {
        late_energy(
            self.volume_m3,
            self.surface_m2,
            self.alpha_mean,
            self.max_order,
            speed_of_sound_mps,
        )
    }

    /// The diffuse tail of this room as heard by microphones `mic_spacing_m`
    /// apart, sampled at `sample_rate_hz`, with its directions drawn from
    /// `seed`.
    pub fn tail_params(
        &self,
        sample_rate_hz: u32,
        mic_spacing_m: f64,
        speed_of_sound_mps: f64,
        seed: u64,
    ) -> TailParams {
        let (energy, pre_delay_s) = self.tail(speed_of_sound_mps);
        TailParams {
            sample_rate_hz: f64::from(sample_rate_hz),
            rt60_s: self.rt60_s,
            mic_spacing_m,
            speed_of_sound_mps,
            pre_delay_s,
            energy,
            seed,
            origin_m: self.tail_origin_m,
            reach_m: self.tail_reach_m,
        }
    }
}

/// The index `i` of the written wall `walls_m[i] → walls_m[i + 1]` that is
/// the polygon edge `a → b` in either direction.
fn written_wall(walls_m: &[[f64; 2]], a: Vec2, b: Vec2) -> Option<usize> {
    let n = walls_m.len();
    (0..n).find(|&i| {
        let (p, q) = (
            Vec2::from_array(walls_m[i]),
            Vec2::from_array(walls_m[(i + 1) % n]),
        );
        (p.dist(a) < 1e-9 && q.dist(b) < 1e-9) || (p.dist(b) < 1e-9 && q.dist(a) < 1e-9)
    })
}

#[cfg(test)]
mod tests;
