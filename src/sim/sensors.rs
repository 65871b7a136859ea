//! Simulated sensors: infrared distance sensors and wheel encoders.
//!
//! Purpose: what the controller would read from the real robot's sensors,
//! computed from the world and the plant's true state, with the real
//! sensors' imperfections, deterministic for a seed.
//!
//! Infrared (Sharp GP2Y0A-type triangulating rangers, 4–80 cm): each sensor
//! sits at a pose in the robot frame (x forward, y left, direction CCW from
//! forward); its beam is ray-cast against the walls and all obstacles (low
//! and high both block infrared). The beam is one ray, or three (centre and
//! ± `beam_half_angle_rad`, nearest wins) for a beam of finite width. What
//! the sensor reports, after the usual voltage-to-distance conversion clamped
//! to the sensor's range:
//! - in range: the true distance plus Gaussian noise whose deviation grows
//!   with the square of the distance (the output voltage goes as 1/d, so a
//!   fixed voltage noise becomes `σ(d) = σ_floor + σ_max·(d/d_max)²`),
//!   clamped to `[min, max]` ([`IrStatus::InRange`]);
//! - nothing within range: `max_range_m`, the reading of the sensor's floor
//!   voltage ([`IrStatus::OutOfRange`]);
//! - closer than `min_range_m`: the output voltage of these sensors falls
//!   again below the minimum range, so the reading folds back to a *larger*
//!   distance, `min² / d` (clamped to the range) — the real hazard of an
//!   object pressed against the sensor ([`IrStatus::TooClose`]);
//! - dropout (probability per reading): no value ([`IrStatus::Dropout`]).
//!
//! Encoders: on each motor shaft, `ppr` lines, ×4 quadrature decoding, so
//! `ppr·4·N` counts per wheel turn through the gear ratio `N`. The count is
//! `floor(θ_motor / 2π · ppr · 4)` (quantisation); a dropout loses one read
//! (the hardware counter keeps counting, so the next read catches up).
//!
//! Invariants: reads never allocate; each component draws from its own
//! random stream, a fixed number of draws per read, so the same seed gives
//! bit-identical readings.

use super::geometry::Vec2;
use super::plant::Pose;
use super::rng::{Stream, stream};
use super::world::{Medium, World};
use super::{SimError, check_range};

/// An infrared sensor's mounting in the robot frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IrSensorPose {
    /// Position in the robot frame (x forward, y left), m.
    pub position_m: [f64; 2],
    /// Beam direction, rad, CCW from the robot's forward axis.
    pub direction_rad: f64,
    /// Below this the reading folds back, m (4 cm).
    pub min_range_m: f64,
    /// Nothing is reported beyond this, m (80 cm).
    pub max_range_m: f64,
}

impl IrSensorPose {
    /// A sensor with the paper's 4–80 cm range.
    pub fn new(position_m: [f64; 2], direction_rad: f64) -> IrSensorPose {
        IrSensorPose {
            position_m,
            direction_rad,
            min_range_m: 0.04,
            max_range_m: 0.80,
        }
    }
}

/// Noise and dropout of the infrared sensors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IrParams {
    /// Add measurement noise.
    pub noise: bool,
    /// Noise deviation at the maximum range, m.
    pub noise_std_at_max_m: f64,
    /// Noise deviation floor, m.
    pub noise_floor_m: f64,
    /// Probability that a reading is lost.
    pub dropout_prob: f64,
    /// Half-width of the beam, rad; 0 for a single ray.
    pub beam_half_angle_rad: f64,
}

impl Default for IrParams {
    fn default() -> Self {
        IrParams {
            noise: true,
            noise_std_at_max_m: 0.02,
            noise_floor_m: 0.002,
            dropout_prob: 0.0,
            beam_half_angle_rad: 0.0,
        }
    }
}

/// What kind of reading a sensor gave.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum IrStatus {
    /// Something within range.
    #[default]
    InRange,
    /// Nothing within range: reports the maximum range.
    OutOfRange,
    /// Closer than the minimum range: the reading folded back.
    TooClose,
    /// No reading this time.
    Dropout,
}

/// One infrared reading.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SimIrReading {
    /// What the sensor reports, m; `None` on dropout.
    pub distance_m: Option<f64>,
    /// Ground truth: the nearest hit within the maximum range, m.
    pub true_distance_m: Option<f64>,
    /// The kind of reading.
    pub status: IrStatus,
}

/// A set of infrared sensors with their random stream.
#[derive(Debug, Clone)]
pub struct IrArray {
    sensors: Vec<IrSensorPose>,
    params: IrParams,
    rng: Stream,
}

impl IrArray {
    /// Checks the sensors and parameters. Allocates.
    pub fn new(sensors: &[IrSensorPose], params: IrParams, seed: u64) -> Result<IrArray, SimError> {
        for s in sensors {
            check_range("ir.position_m[0]", s.position_m[0], -10.0, 10.0)?;
            check_range("ir.position_m[1]", s.position_m[1], -10.0, 10.0)?;
            check_range("ir.direction_rad", s.direction_rad, -10.0, 10.0)?;
            check_range("ir.min_range_m", s.min_range_m, 0.0, 10.0)?;
            check_range(
                "ir.max_range_m",
                s.max_range_m,
                s.min_range_m.max(1e-3),
                100.0,
            )?;
        }
        check_range("ir.noise_std_at_max_m", params.noise_std_at_max_m, 0.0, 1.0)?;
        check_range("ir.noise_floor_m", params.noise_floor_m, 0.0, 1.0)?;
        check_range("ir.dropout_prob", params.dropout_prob, 0.0, 1.0)?;
        check_range(
            "ir.beam_half_angle_rad",
            params.beam_half_angle_rad,
            0.0,
            0.5,
        )?;
        Ok(IrArray {
            sensors: sensors.to_vec(),
            params,
            rng: Stream::new(seed, stream::INFRARED),
        })
    }

    /// Number of sensors.
    pub fn len(&self) -> usize {
        self.sensors.len()
    }

    /// No sensors.
    pub fn is_empty(&self) -> bool {
        self.sensors.is_empty()
    }

    /// The true distance along sensor `s`'s beam from the robot at `pose`,
    /// up to `max_m`, or `None`.
    pub(crate) fn true_distance(
        &self,
        world: &World,
        pose: &Pose,
        s: &IrSensorPose,
        max_m: f64,
    ) -> Option<f64> {
        let origin = pose.to_world(Vec2::from_array(s.position_m));
        let dir = pose.heading_rad + s.direction_rad;
        let cast = |a: f64| {
            world
                .ray_cast(origin, Vec2::from_angle(a), max_m, Medium::Infrared)
                .map(|h| h.distance_m)
        };
        let mut best = cast(dir);
        let h = self.params.beam_half_angle_rad;
        if h > 0.0 {
            for a in [dir - h, dir + h] {
                if let Some(d) = cast(a) {
                    best = Some(best.map_or(d, |b: f64| b.min(d)));
                }
            }
        }
        best
    }

    /// Reads every sensor for the robot at `pose` into `out` (one per
    /// sensor, in order).
    pub fn read(
        &mut self,
        world: &World,
        pose: &Pose,
        out: &mut [SimIrReading],
    ) -> Result<(), SimError> {
        if out.len() != self.sensors.len() {
            return Err(SimError::BufferLength {
                got: out.len(),
                expected: self.sensors.len(),
            });
        }
        let p = self.params;
        for (i, o) in out.iter_mut().enumerate() {
            let s = self.sensors[i];
            let truth = if pose.is_finite() {
                self.true_distance(world, pose, &s, s.max_range_m)
            } else {
                None
            };
            // Fixed draws per reading: one normal when noisy, one uniform
            // when dropout is on.
            let z = if p.noise { self.rng.normal() } else { 0.0 };
            let dropped = self.rng.chance(p.dropout_prob);
            *o = if dropped {
                SimIrReading {
                    distance_m: None,
                    true_distance_m: truth,
                    status: IrStatus::Dropout,
                }
            } else {
                report(&s, &p, truth, z)
            };
        }
        Ok(())
    }
}

fn report(s: &IrSensorPose, p: &IrParams, truth: Option<f64>, z: f64) -> SimIrReading {
    let (lo, hi) = (s.min_range_m, s.max_range_m);
    match truth {
        None => SimIrReading {
            distance_m: Some(hi),
            true_distance_m: None,
            status: IrStatus::OutOfRange,
        },
        Some(d) if d < lo => {
            let folded = if d > 0.0 { lo * lo / d } else { hi };
            SimIrReading {
                distance_m: Some(folded.clamp(lo, hi)),
                true_distance_m: Some(d),
                status: IrStatus::TooClose,
            }
        }
        Some(d) => {
            let r = d / hi;
            let sigma = p.noise_floor_m + p.noise_std_at_max_m * r * r;
            SimIrReading {
                distance_m: Some((d + sigma * z).clamp(lo, hi)),
                true_distance_m: Some(d),
                status: IrStatus::InRange,
            }
        }
    }
}

/// The wheel encoders.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncoderParams {
    /// Lines per motor revolution (the paper: 500).
    pub ppr: u32,
    /// Edges counted per line (×4 quadrature).
    pub quadrature: u32,
    /// Motor turns per wheel turn (the plant's gear ratio).
    pub gear_ratio: f64,
    /// Probability that a read is lost.
    pub dropout_prob: f64,
}

impl Default for EncoderParams {
    fn default() -> Self {
        EncoderParams {
            ppr: 500,
            quadrature: 4,
            gear_ratio: super::plant::MotorParams::default().gear_ratio,
            dropout_prob: 0.0,
        }
    }
}

impl EncoderParams {
    /// Counts per wheel revolution: `ppr · quadrature · gear_ratio`.
    pub fn counts_per_wheel_rev(&self) -> f64 {
        f64::from(self.ppr) * f64::from(self.quadrature) * self.gear_ratio
    }
}

/// Both wheel encoders with their random stream.
#[derive(Debug, Clone)]
pub struct Encoders {
    params: EncoderParams,
    counts_per_rad: f64,
    rng: Stream,
}

impl Encoders {
    /// Checks the parameters.
    pub fn new(params: EncoderParams, seed: u64) -> Result<Encoders, SimError> {
        if params.ppr == 0 || params.quadrature == 0 {
            return Err(SimError::Parameter {
                name: "encoder.ppr",
                message: "ppr and quadrature must be positive".into(),
            });
        }
        check_range("encoder.gear_ratio", params.gear_ratio, 1.0, 10_000.0)?;
        check_range("encoder.dropout_prob", params.dropout_prob, 0.0, 1.0)?;
        Ok(Encoders {
            params,
            counts_per_rad: params.counts_per_wheel_rev() / std::f64::consts::TAU,
            rng: Stream::new(seed, stream::ENCODERS),
        })
    }

    #[cfg(test)]
    /// The parameters.
    pub(crate) fn params(&self) -> &EncoderParams {
        &self.params
    }

    /// The quantised count for a wheel angle (no dropout).
    pub(crate) fn count(&self, wheel_angle_rad: f64) -> i64 {
        let c = (wheel_angle_rad * self.counts_per_rad).floor();
        if c.is_finite() {
            // Saturating float-to-int conversion; far beyond any run.
            c as i64
        } else {
            0
        }
    }

    /// Reads both counters `[left, right]`; `None` for a lost read.
    pub fn read(&mut self, wheel_angle_rad: [f64; 2]) -> [Option<i64>; 2] {
        let mut out = [None; 2];
        for (o, &a) in out.iter_mut().zip(&wheel_angle_rad) {
            let dropped = self.rng.chance(self.params.dropout_prob);
            *o = (!dropped).then(|| self.count(a));
        }
        out
    }
}

#[cfg(test)]
mod tests;
