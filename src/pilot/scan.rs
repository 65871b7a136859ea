//! Active sensing of the infrared blind spot: a gentle weave while driving.
//!
//! Purpose: sensors 30° and 70° off the heading never look along the
//! centre line: while the robot drives straight, their beams diverge from
//! it, so a post, a thin bar end-on or a corner pointing at the robot stays
//! unseen until the body touches it (memory cannot remember what was never
//! seen). Turning the robot by about 25° swings a front beam onto the
//! centre line ahead.
//!
//! Algorithm: while the sound is followed, a sinusoidal offset
//! `A·sin(2π t / period)` is added to the bearing handed on, so the
//! reference model itself weaves the heading by about ±A (its yaw dynamics
//! pass a 4 s period almost unattenuated). The amplitude fades linearly
//! from full at an approach error `r_d − r_s ≥ full_err_m` to zero at
//! `off_err_m`, so the final approach is straight (the success criterion
//! asks for the heading within 15°). The weave also produces the turning
//! the front/back test needs.
//!
//! Before driving off (the first `look_s` after arming) the robot looks
//! round on the spot: the offset is `look_deg·sin(2π t / look_s)` with the
//! approach held, one swing left and one right, which sweeps the beams over
//! everything within reach in front and gives the front/back test a real
//! turn to judge.
//!
//! Invariants: no allocation; the offset is finite and within ±A (±look_deg
//! while looking round).

use super::ScanConfig;
use crate::controller::IrSensorConfig;

/// Half-width of the wedge ahead that no infrared beam ever looks into,
/// deg: the smallest angle between a forward-looking beam and the heading,
/// less the weave's amplitude (`[pilot.scan]`, when on). Radial beams from
/// a robot driving straight never cross the centre line ahead, so an object
/// narrower than this wedge straight ahead is not seen until it touches the
/// body (BENCHMARKS.md, the "weave amplitude" row). `None`: some beam
/// reaches the centre line during the weave, or no beam looks forward.
pub(crate) fn blind_wedge_deg(sensors: &[IrSensorConfig], scan: &ScanConfig) -> Option<f64> {
    let nearest = sensors
        .iter()
        .map(|s| s.beam_rad().to_degrees().abs())
        .filter(|a| *a < 90.0)
        .fold(f64::INFINITY, f64::min);
    let weave = if scan.enabled {
        scan.amplitude_deg
    } else {
        0.0
    };
    let wedge = nearest - weave;
    (nearest.is_finite() && wedge > 1e-9).then_some(wedge)
}

/// Run-time parameters (angles in radians).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanParams {
    /// Amplitude, rad.
    pub amplitude_rad: f64,
    /// Period, s.
    pub period_s: f64,
    /// Full amplitude at or beyond this approach error, m.
    pub full_err_m: f64,
    /// No weave at or below this approach error, m.
    pub off_err_m: f64,
    /// Duration of the look round at the start, s (0: none).
    pub look_s: f64,
    /// Amplitude of the look round, rad.
    pub look_rad: f64,
}

impl ScanParams {
    /// The run-time form of `[pilot.scan]` (validated).
    pub(crate) fn new(sc: &ScanConfig) -> ScanParams {
        ScanParams {
            amplitude_rad: sc.amplitude_deg.to_radians(),
            period_s: sc.period_s,
            full_err_m: sc.full_err_m,
            off_err_m: sc.off_err_m,
            look_s: sc.look_s,
            look_rad: sc.look_deg.to_radians(),
        }
    }
}

/// The weave's phase.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Scan {
    t_s: f64,
    since_arm_s: f64,
}

impl Scan {
    /// Back to phase zero (and a new look round).
    pub(crate) fn clear(&mut self) {
        *self = Scan::default();
    }

    /// While looking round at the start: the offset (advancing by `dt_s`).
    pub(crate) fn look(&mut self, dt_s: f64, p: &ScanParams) -> Option<f64> {
        // (A tolerance: the time is a sum of steps.)
        if self.since_arm_s >= p.look_s - 1e-9 {
            return None;
        }
        self.since_arm_s += dt_s;
        let x = (std::f64::consts::TAU * self.since_arm_s / p.look_s).sin();
        Some(p.look_rad * x)
    }

    /// Advances by `dt_s` and returns the bearing offset for an approach
    /// error `err_m` (`None`: no distance known, full amplitude).
    pub(crate) fn offset(&mut self, err_m: Option<f64>, dt_s: f64, p: &ScanParams) -> f64 {
        self.t_s = (self.t_s + dt_s) % p.period_s;
        let k = match err_m {
            None => 1.0,
            Some(e) if p.full_err_m > p.off_err_m => {
                ((e - p.off_err_m) / (p.full_err_m - p.off_err_m)).clamp(0.0, 1.0)
            }
            Some(e) => f64::from(u8::from(e > p.off_err_m)),
        };
        k * p.amplitude_rad * (std::f64::consts::TAU * self.t_s / p.period_s).sin()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> ScanParams {
        ScanParams {
            amplitude_rad: 0.4,
            period_s: 4.0,
            full_err_m: 0.6,
            off_err_m: 0.2,
            look_s: 2.0,
            look_rad: 1.0,
        }
    }

    #[test]
    fn the_blind_wedge_is_the_nearest_beam_less_the_weave() {
        let robot = crate::controller::RobotConfig::default();
        let mut sc = ScanConfig::default();
        // Table I's sensors: 30° and 70° off the heading; the weave ±25°.
        let w = blind_wedge_deg(&robot.ir_sensors, &sc).expect("a wedge");
        assert!((w - 5.0).abs() < 1e-9, "{w}");
        sc.enabled = false;
        let w = blind_wedge_deg(&robot.ir_sensors, &sc).expect("a wedge");
        assert!((w - 30.0).abs() < 1e-9, "{w}");
        sc.enabled = true;
        sc.amplitude_deg = 35.0;
        assert_eq!(blind_wedge_deg(&robot.ir_sensors, &sc), None);
        // A sensor looking straight ahead closes it; none at all has none.
        let mut five = robot.ir_sensors.clone();
        let mut centre = five[0].clone();
        centre.xi_deg = 90.0;
        five.push(centre);
        sc.amplitude_deg = 25.0;
        assert_eq!(blind_wedge_deg(&five, &sc), None);
        assert_eq!(blind_wedge_deg(&[], &sc), None);
    }

    #[test]
    fn looks_round_once_after_arming() {
        let p = params();
        let mut s = Scan::default();
        let xs: Vec<Option<f64>> = (0..500).map(|_| s.look(0.005, &p)).collect();
        assert!(xs[..400].iter().all(Option::is_some));
        assert!(xs[400..].iter().all(Option::is_none));
        let v: Vec<f64> = xs.iter().flatten().copied().collect();
        assert!((v[99] - 1.0).abs() < 1e-3 && (v[299] + 1.0).abs() < 1e-3);
        s.clear();
        assert!(s.look(0.005, &p).is_some());
    }

    #[test]
    fn weaves_with_the_amplitude_and_period_far_away() {
        let p = params();
        let mut s = Scan::default();
        let dt = 0.005;
        let xs: Vec<f64> = (0..1600).map(|_| s.offset(Some(2.0), dt, &p)).collect();
        let max = xs.iter().cloned().fold(f64::MIN, f64::max);
        let min = xs.iter().cloned().fold(f64::MAX, f64::min);
        assert!((max - 0.4).abs() < 1e-3 && (min + 0.4).abs() < 1e-3);
        // Quarter period (1 s): the peak.
        assert!((xs[199] - 0.4).abs() < 1e-3, "{}", xs[199]);
        // Two full periods in 8 s: eight sign changes... at least four.
        let changes = xs
            .windows(2)
            .filter(|w| w[0].signum() != w[1].signum())
            .count();
        assert!((3..=5).contains(&changes), "{changes}");
    }

    #[test]
    fn fades_out_on_the_final_approach() {
        let p = params();
        let mut s = Scan::default();
        let quarter = |s: &mut Scan, e: Option<f64>| {
            s.clear();
            let mut v = 0.0;
            for _ in 0..200 {
                v = s.offset(e, 0.005, &p);
            }
            v
        };
        assert!((quarter(&mut s, Some(0.4)) - 0.2).abs() < 1e-3);
        assert_eq!(quarter(&mut s, Some(0.1)), 0.0);
        assert!((quarter(&mut s, None) - 0.4).abs() < 1e-3);
    }
}
