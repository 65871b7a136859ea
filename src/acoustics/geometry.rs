//! Microphone-pair geometry: positions, path-length differences and the
//! lateral angle that two microphones can physically measure.
//!
//! Purpose: the one place that turns 3-D positions into the ground truth the
//! localizer is judged against, and into the delays the simulator applies.
//!
//! Algorithm: for a source at `s` and microphones at `l` (left, channel 0) and
//! `r` (right), the path-length difference is `Δ = |s − r| − |s − l|` (positive
//! when the sound reaches the LEFT microphone first), the interaural time
//! difference is `t_l = Δ / v_s` and the true lateral angle is
//! `asin(Δ / d_m)` with `d_m = |l − r|` (the paper's eq. 5 read backwards).
//! A far source in the horizontal plane gives the azimuth itself; an elevated
//! or near source gives the smaller angle of its cone of confusion.
//!
//! Invariants: angles follow ROS REP-103 (x forward, y left, counter-clockwise
//! positive), so a source on the left has a positive lateral angle; every
//! function is pure and total (degenerate input gives a finite, clamped
//! result, never a panic).

/// A point or vector in metres, `[x, y, z]` (REP-103: x forward, y left, z up).
pub type Point3 = [f64; 3];

/// Speed of sound in dry air at `temperature_c` degrees Celsius, in m/s:
/// `331.3·sqrt(1 + T/273.15)` (343.2 m/s at 20 °C). Temperatures below
/// absolute zero are clamped to it.
pub(crate) fn speed_of_sound_mps(temperature_c: f64) -> f64 {
    331.3 * (1.0 + temperature_c / 273.15).max(0.0).sqrt()
}

/// Euclidean distance between two points, metres.
pub fn distance(a: Point3, b: Point3) -> f64 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

/// Two omnidirectional microphones. Channel 0 is `left`, channel 1 `right`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MicPair {
    /// Position of the left microphone (channel 0), metres.
    pub left: Point3,
    /// Position of the right microphone (channel 1), metres.
    pub right: Point3,
}

impl MicPair {
    /// A pair centred at `center`, `spacing_m` apart, on a robot whose heading
    /// (its x axis) points at `yaw_rad` counter-clockwise from the world x
    /// axis. The left microphone sits at `+spacing_m/2` along the robot's y
    /// axis (its left), both at the height of `center`.
    pub fn on_robot(center: Point3, yaw_rad: f64, spacing_m: f64) -> Self {
        let h = 0.5 * spacing_m;
        // Robot y axis (left) in world coordinates.
        let (s, c) = yaw_rad.sin_cos();
        let y_axis = [-s, c];
        MicPair {
            left: [
                center[0] + h * y_axis[0],
                center[1] + h * y_axis[1],
                center[2],
            ],
            right: [
                center[0] - h * y_axis[0],
                center[1] - h * y_axis[1],
                center[2],
            ],
        }
    }

    /// Distance between the microphones, `d_m`, metres.
    pub(crate) fn spacing_m(&self) -> f64 {
        distance(self.left, self.right)
    }

    /// Midpoint of the pair (the origin O_r of the paper's Fig. 2).
    pub fn center(&self) -> Point3 {
        [
            0.5 * (self.left[0] + self.right[0]),
            0.5 * (self.left[1] + self.right[1]),
            0.5 * (self.left[2] + self.right[2]),
        ]
    }

    /// Path-length difference `|s − right| − |s − left|`, metres: positive
    /// when the sound reaches the left microphone first.
    pub(crate) fn path_difference_m(&self, source: Point3) -> f64 {
        distance(source, self.right) - distance(source, self.left)
    }

    #[cfg(test)]
    /// Interaural time difference `t_l` for a sound travelling at
    /// `speed_mps`, seconds: positive when the left microphone hears it first.
    pub(crate) fn itd_s(&self, source: Point3, speed_mps: f64) -> f64 {
        self.path_difference_m(source) / speed_mps
    }

    /// The true lateral angle of `source`: `asin(Δ / d_m)`, radians, positive
    /// on the left. The ratio is clamped to `[−1, 1]`; a pair with zero
    /// spacing gives 0.
    pub fn lateral_angle_rad(&self, source: Point3) -> f64 {
        let d = self.spacing_m();
        if d <= 0.0 {
            return 0.0;
        }
        (self.path_difference_m(source) / d).clamp(-1.0, 1.0).asin()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speed_of_sound_at_known_temperatures() {
        assert!((speed_of_sound_mps(0.0) - 331.3).abs() < 1e-12);
        assert!((speed_of_sound_mps(20.0) - 343.21).abs() < 0.01);
        assert_eq!(speed_of_sound_mps(-400.0), 0.0);
    }

    #[test]
    fn source_on_the_left_has_positive_angle_and_itd() {
        // Robot at the origin facing +x; +y is its left.
        let m = MicPair::on_robot([0.0, 0.0, 0.3], 0.0, 0.3);
        assert!(m.left[1] > 0.0 && m.right[1] < 0.0);
        let left_src = [1.0, 1.0, 0.3];
        assert!(m.lateral_angle_rad(left_src) > 0.0);
        assert!(m.itd_s(left_src, 343.0) > 0.0);
        let right_src = [1.0, -1.0, 0.3];
        assert!(m.lateral_angle_rad(right_src) < 0.0);
        // Straight ahead and straight behind: zero.
        assert!(m.lateral_angle_rad([2.0, 0.0, 0.3]).abs() < 1e-12);
        assert!(m.lateral_angle_rad([-2.0, 0.0, 1.3]).abs() < 1e-12);
    }

    #[test]
    fn far_source_in_plane_gives_its_azimuth_for_any_heading() {
        for yaw_deg in [-170.0f64, -45.0, 0.0, 30.0, 120.0] {
            let yaw = yaw_deg.to_radians();
            let m = MicPair::on_robot([1.0, 2.0, 0.0], yaw, 0.3);
            assert!((m.spacing_m() - 0.3).abs() < 1e-12);
            for az_deg in [-80.0f64, -30.0, 0.0, 10.0, 60.0, 85.0] {
                let a = yaw + az_deg.to_radians();
                let src = [1.0 + 1e5 * a.cos(), 2.0 + 1e5 * a.sin(), 0.0];
                let got = m.lateral_angle_rad(src).to_degrees();
                assert!(
                    (got - az_deg).abs() < 1e-3,
                    "yaw {yaw_deg} az {az_deg}: {got}"
                );
            }
        }
    }

    #[test]
    fn elevation_shrinks_the_lateral_angle() {
        let m = MicPair::on_robot([0.0, 0.0, 0.0], 0.0, 0.3);
        let flat = m.lateral_angle_rad([0.0, 1000.0, 0.0]).to_degrees();
        let high = m.lateral_angle_rad([0.0, 1000.0, 1000.0]).to_degrees();
        assert!((flat - 90.0).abs() < 0.1);
        assert!((high - 45.0).abs() < 0.1, "{high}");
    }
}
