//! `[pilot]`: the switches and parameters of the pilot's improvements over
//! the paper's controller, and their compact run-time form.
//!
//! Every improvement is ON by default, switch by switch: a file that omits
//! `[pilot]`, or names one sub-table without its `enabled`, still gets the
//! safe pilot (the paper's controller collides, so it must never
//! be what a partial file falls back to). [`PilotConfig::paper`] (the CLI's
//! `--pilot paper`, `config/paper.toml`) switches all of them off, which is
//! the paper's controller exactly.
//!
//! Every improvement is listed once, in [`PilotConfig::SWITCHES`] (its
//! sub-table's name, its switch, its validation); the presets, the checks
//! and the CLI's pilot names go through that table. Each improvement's
//! run-time parameters are built from its own sub-table by a constructor
//! in its own file (`MemoryParams::new` in `memory.rs`, …, and
//! [`ApproachConfig::lead_s`] here), which [`super::PilotParams::new`]
//! only calls.
//!
//! Invariants: after [`Validate`] passes every number is finite and in its
//! documented range, and the real plus virtual infrared sensors fit in
//! [`MAX_IR_SENSORS`] (checked by [`MemoryConfig::validate_fit`], which
//! [`super::PilotParams`] calls: it needs `[robot]`).

use super::source_track::SourceTrackConfig;
use crate::config::{Validate, Validator};
use crate::controller::{
    ControllerConfig, IrSensorConfig, MAX_IR_SENSORS, RobotConfig, SensorSide,
};
use serde::{Deserialize, Serialize};

/// `[pilot]`: the robot's "brain" around the reference-model controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct PilotConfig {
    /// Short-term obstacle memory in the odometry frame (the blind spot).
    pub memory: MemoryConfig,
    /// Front/back disambiguation of the two-microphone bearing.
    pub front_back: FrontBackConfig,
    /// Search when the sound is lost.
    pub search: SearchConfig,
    /// Gap steering on the obstacle memory (needs `memory`).
    pub steer: SteerConfig,
    /// Active sensing of the blind spot: a weave while driving.
    pub scan: ScanConfig,
    /// A damped final approach that comes to rest at r_s without overshoot.
    pub approach: ApproachConfig,
    /// A held sound carried to the pose of now by odometry.
    pub carry: CarryConfig,
    /// The bearing-only source estimator, an observer (not an
    /// improvement: it does not steer, so it is not one of
    /// [`PilotConfig::SWITCHES`] and the presets leave it as it is).
    pub source_track: SourceTrackConfig,
}

/// One improvement's switch: the single list of the improvements that the
/// presets, the checks and the CLI's pilot names go through.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Switch {
    /// The sub-table, as in `[pilot.<name>]`.
    pub name: &'static str,
    /// Whether the improvement is on.
    pub enabled: fn(&PilotConfig) -> bool,
    /// Switches the improvement on or off, keeping its parameters.
    pub set: fn(&mut PilotConfig, bool),
    /// The sub-table, to validate.
    section: fn(&PilotConfig) -> &dyn Validate,
}

/// The [`Switch`] of the sub-table `field` of [`PilotConfig`] (its name is
/// the field's, so the TOML key cannot drift from it).
macro_rules! switch {
    ($field:ident) => {
        Switch {
            name: stringify!($field),
            enabled: |c| c.$field.enabled,
            set: |c, on| c.$field.enabled = on,
            section: |c| &c.$field,
        }
    };
}

impl PilotConfig {
    /// Every improvement's switch, in the order of the sub-tables.
    pub(crate) const SWITCHES: [Switch; 7] = [
        switch!(memory),
        switch!(front_back),
        switch!(search),
        switch!(steer),
        switch!(scan),
        switch!(approach),
        switch!(carry),
    ];

    #[cfg(test)]
    /// The sub-tables with a switch that are not improvements: they observe
    /// and report, never steer, so the presets leave them as they are.
    pub(crate) const OBSERVERS: [&'static str; 1] = ["source_track"];

    /// The paper's controller: every improvement off.
    pub fn paper() -> PilotConfig {
        let mut c = PilotConfig::default();
        c.set_all(false);
        c
    }

    /// Switches every improvement on or off, keeping their parameters.
    pub(crate) fn set_all(&mut self, on: bool) {
        for s in Self::SWITCHES {
            (s.set)(self, on);
        }
    }

    /// Every improvement on, with the default parameters (the default).
    pub fn improved() -> PilotConfig {
        PilotConfig::default()
    }

    /// [`Self::improved`] when `improved`, else [`Self::paper`].
    pub fn improved_if(improved: bool) -> PilotConfig {
        if improved {
            PilotConfig::improved()
        } else {
            PilotConfig::paper()
        }
    }

    /// Whether any improvement is on.
    pub(crate) fn any_enabled(&self) -> bool {
        Self::SWITCHES.iter().any(|s| (s.enabled)(self))
    }

    /// Whether every improvement is on.
    pub(crate) fn all_enabled(&self) -> bool {
        Self::SWITCHES.iter().all(|s| (s.enabled)(self))
    }
}

impl Validate for PilotConfig {
    fn validate(&self, v: &mut Validator) {
        for s in Self::SWITCHES {
            v.section(s.name, |v| (s.section)(self).validate(v));
        }
        if self.steer.enabled && !self.memory.enabled {
            v.error("steer.enabled", "gap steering needs pilot.memory.enabled");
        }
        v.section("source_track", |v| self.source_track.validate(v));
    }
}

/// `[pilot.memory]`: infrared hits remembered in the odometry frame and
/// replayed as readings of virtual sensors that fill the real sensors' gaps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MemoryConfig {
    /// Switch.
    pub enabled: bool,
    /// A remembered point is forgotten after this long, s.
    pub duration_s: f64,
    /// A sensor's new hit closer than this to its last remembered one
    /// refreshes that point instead of adding one, m.
    pub min_spacing_m: f64,
    /// Points farther than this from the robot are forgotten, m.
    pub forget_distance_m: f64,
    /// Only readings closer than this are remembered (far readings are the
    /// noisiest), m.
    pub record_max_m: f64,
    /// Half-width of the cone in which a (virtual or real) sensor sees a
    /// remembered point, deg.
    pub cone_half_width_deg: f64,
    /// Also let the real sensors' slots see remembered points (the nearer
    /// of the measured and the remembered distance is used).
    pub apply_to_real: bool,
    /// Virtual sensors (same keys as `[[robot.ir_sensors]]`); they read only
    /// the memory. Appended after the real sensors.
    pub virtual_sensors: Vec<IrSensorConfig>,
}

fn virtual_sensor(
    side: SensorSide,
    xi_deg: f64,
    alpha: f64,
    beta: f64,
    beam_offset_deg: f64,
) -> IrSensorConfig {
    IrSensorConfig {
        side,
        xi_deg,
        alpha,
        beta,
        inset_m: 0.07,
        beam_offset_deg,
    }
}

impl Default for MemoryConfig {
    fn default() -> Self {
        MemoryConfig {
            enabled: true,
            duration_s: 8.0,
            min_spacing_m: 0.04,
            forget_distance_m: 2.0,
            record_max_m: 0.7,
            cone_half_width_deg: 12.0,
            apply_to_real: true,
            // Between and beside the real beams (30° and 70° off the
            // heading): two looking straight ahead from 8° off the centre
            // line, then 50° and 90° off the heading on each side.
            virtual_sensors: vec![
                virtual_sensor(SensorSide::Left, 82.0, 4.0, 4.0, -8.0),
                virtual_sensor(SensorSide::Left, 40.0, 5.0, 2.0, 0.0),
                virtual_sensor(SensorSide::Left, 0.0, 3.0, 0.0, 0.0),
                virtual_sensor(SensorSide::Right, 82.0, 4.0, 4.0, 8.0),
                virtual_sensor(SensorSide::Right, 40.0, 5.0, 2.0, 0.0),
                virtual_sensor(SensorSide::Right, 0.0, 3.0, 0.0, 0.0),
            ],
        }
    }
}

impl MemoryConfig {
    /// The virtual sensors must fit beside `robot`'s real ones in the
    /// controller's [`MAX_IR_SENSORS`] (when the memory is on).
    pub(crate) fn validate_fit(&self, robot: &RobotConfig, v: &mut Validator) {
        let real_ir = robot.ir_sensors.len();
        if self.enabled && real_ir + self.virtual_sensors.len() > MAX_IR_SENSORS {
            v.error(
                "memory.virtual_sensors",
                format!(
                    "{real_ir} real and {} virtual sensors exceed the {MAX_IR_SENSORS} the controller takes",
                    self.virtual_sensors.len()
                ),
            );
        }
    }

    /// `robot` with the virtual sensors appended after the real ones, when
    /// the memory is on (allocates: off the real-time path).
    pub(crate) fn with_virtual_sensors(&self, robot: &RobotConfig) -> RobotConfig {
        let mut extended = robot.clone();
        if self.enabled {
            extended
                .ir_sensors
                .extend(self.virtual_sensors.iter().cloned());
        }
        extended
    }
}

impl Validate for MemoryConfig {
    fn validate(&self, v: &mut Validator) {
        v.range("duration_s", self.duration_s, 0.01, 600.0);
        v.range("min_spacing_m", self.min_spacing_m, 0.001, 1.0);
        v.range("forget_distance_m", self.forget_distance_m, 0.1, 100.0);
        v.range("record_max_m", self.record_max_m, 0.01, 10.0);
        v.range("cone_half_width_deg", self.cone_half_width_deg, 0.0, 60.0);
        for (i, s) in self.virtual_sensors.iter().enumerate() {
            v.section(&format!("virtual_sensors[{i}]"), |v| {
                v.range("xi_deg", s.xi_deg, -90.0, 90.0);
                v.range("alpha", s.alpha, 0.0, 1000.0);
                v.range("beta", s.beta, 0.0, 1000.0);
                v.range("inset_m", s.inset_m, 0.0, 1.0);
                v.range("beam_offset_deg", s.beam_offset_deg, -90.0, 90.0);
            });
        }
    }
}

/// `[pilot.front_back]`: two microphones hear a source behind as its mirror
/// image in front; turning tells them apart (see `front_back.rs`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FrontBackConfig {
    /// Switch.
    pub enabled: bool,
    /// Memory of the evidence (exponential forgetting), s.
    pub window_s: f64,
    /// Lag applied to the motion before it is compared with the bearing:
    /// the localizer's averaging and frame delay, s.
    pub lag_s: f64,
    /// |regression slope| needed to decide (+1 front, −1 back).
    pub decide_slope: f64,
    /// Expected change of sin ψ over the window needed to decide.
    pub min_excitation: f64,
    /// While "behind", a raw bearing beyond this means the source has come
    /// round to the side: it is in front from now on, deg.
    pub crossover_deg: f64,
    /// Distance assumed when the level gives none, m.
    pub default_range_m: f64,
    /// Bearing offset of the probing turn made when the evidence is too
    /// weak to decide, deg (0: no probe).
    pub probe_deg: f64,
    /// While the source is believed behind, do not approach (turn first).
    pub turn_before_approach: bool,
}

impl Default for FrontBackConfig {
    fn default() -> Self {
        FrontBackConfig {
            enabled: true,
            window_s: 1.5,
            lag_s: 0.1,
            decide_slope: 0.4,
            min_excitation: 0.15,
            crossover_deg: 75.0,
            default_range_m: 2.0,
            probe_deg: 20.0,
            turn_before_approach: true,
        }
    }
}

impl Validate for FrontBackConfig {
    fn validate(&self, v: &mut Validator) {
        v.range("window_s", self.window_s, 0.05, 60.0);
        v.range("lag_s", self.lag_s, 0.0, 5.0);
        v.range("decide_slope", self.decide_slope, 0.0, 1.0);
        v.range("min_excitation", self.min_excitation, 0.0, 10.0);
        v.range("crossover_deg", self.crossover_deg, 0.0, 90.0);
        v.range("default_range_m", self.default_range_m, 0.1, 100.0);
        v.range("probe_deg", self.probe_deg, 0.0, 90.0);
    }
}

/// `[pilot.search]`: what to do while no usable sound arrives.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SearchConfig {
    /// Switch.
    pub enabled: bool,
    /// The sound counts as lost after this long without a fresh valid
    /// estimate, s.
    pub lost_after_s: f64,
    /// Bearing fed to the controller to turn on the spot, deg.
    pub turn_bearing_deg: f64,
    /// Turn this far (odometry) before wandering, deg.
    pub turn_deg: f64,
    /// Then drive forward (infrared avoidance on) this long, s.
    pub wander_s: f64,
    /// Approach distance fed while wandering, m (beyond r_s).
    pub wander_push_m: f64,
}

impl Default for SearchConfig {
    fn default() -> Self {
        SearchConfig {
            enabled: true,
            lost_after_s: 1.5,
            turn_bearing_deg: 60.0,
            turn_deg: 400.0,
            wander_s: 3.0,
            wander_push_m: 0.6,
        }
    }
}

impl Validate for SearchConfig {
    fn validate(&self, v: &mut Validator) {
        v.range("lost_after_s", self.lost_after_s, 0.01, 60.0);
        v.range("turn_bearing_deg", self.turn_bearing_deg, 1.0, 180.0);
        v.range("turn_deg", self.turn_deg, 1.0, 3600.0);
        v.range("wander_s", self.wander_s, 0.0, 60.0);
        v.range("wander_push_m", self.wander_push_m, 0.0, 10.0);
    }
}

/// `[pilot.steer]`: gap steering on the obstacle memory (see `steer.rs`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SteerConfig {
    /// Switch (needs `[pilot.memory] enabled`).
    pub enabled: bool,
    /// Clearance kept beyond the body radius, m.
    pub margin_m: f64,
    /// Free distance that makes a direction fully open, m.
    pub lookahead_m: f64,
    /// Directions with less free distance than this are not taken, m.
    pub open_min_m: f64,
    /// Side gap beyond the body that costs nothing, m.
    pub gap_pref_m: f64,
    /// Spacing of the candidate directions, deg.
    pub sector_deg: f64,
    /// Cost per rad of turning away from the current heading.
    pub heading_weight: f64,
    /// Cost of a free distance short of the need (full at zero), rad.
    pub free_weight: f64,
    /// Cost of a side gap short of `gap_pref_m` (full at zero), rad.
    pub gap_weight: f64,
    /// Cost of passing an obstacle on the other side than decided, rad.
    pub side_weight: f64,
    /// Near the goal, the free distance needed is this fraction of r_d − r_s.
    pub goal_fraction: f64,
    /// Approach error allowed per metre of free distance.
    pub slow_gain: f64,
    /// Free distance at which the approach stops, m.
    pub stop_m: f64,
    /// Largest approach error handed on, m (the model's steady speed in
    /// m/s with Table I's k_v = C_v).
    pub max_err_m: f64,
    /// Re-plan period, s.
    pub period_s: f64,
    /// Within this of r_s (by the level) the paper's controller alone
    /// makes the final approach, m.
    pub final_approach_m: f64,
}

impl Default for SteerConfig {
    fn default() -> Self {
        SteerConfig {
            enabled: true,
            margin_m: 0.06,
            lookahead_m: 1.0,
            open_min_m: 0.3,
            gap_pref_m: 0.15,
            sector_deg: 5.0,
            heading_weight: 0.5,
            free_weight: 1.0,
            gap_weight: 1.0,
            side_weight: 0.8,
            goal_fraction: 0.6,
            slow_gain: 1.0,
            stop_m: 0.1,
            max_err_m: 0.3,
            period_s: 0.02,
            final_approach_m: 0.2,
        }
    }
}

impl Validate for SteerConfig {
    fn validate(&self, v: &mut Validator) {
        v.range("margin_m", self.margin_m, 0.0, 1.0);
        v.range("lookahead_m", self.lookahead_m, 0.05, 10.0);
        v.range("open_min_m", self.open_min_m, 0.0, 10.0);
        v.range("gap_pref_m", self.gap_pref_m, 0.001, 2.0);
        v.range("free_weight", self.free_weight, 0.0, 10.0);
        v.range("gap_weight", self.gap_weight, 0.0, 10.0);
        v.range("sector_deg", self.sector_deg, 2.5, 45.0);
        v.range("heading_weight", self.heading_weight, 0.0, 10.0);
        v.range("side_weight", self.side_weight, 0.0, 10.0);
        v.range("goal_fraction", self.goal_fraction, 0.0, 1.0);
        v.range("slow_gain", self.slow_gain, 0.0, 100.0);
        v.range("stop_m", self.stop_m, 0.0, 5.0);
        v.range("max_err_m", self.max_err_m, 0.01, 100.0);
        v.range("period_s", self.period_s, 0.0, 1.0);
        v.range("final_approach_m", self.final_approach_m, 0.0, 10.0);
    }
}

/// `[pilot.scan]`: a gentle weave that swings the front beams over the
/// blind strip ahead (see `scan.rs`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScanConfig {
    /// Switch.
    pub enabled: bool,
    /// Amplitude of the bearing offset, deg.
    pub amplitude_deg: f64,
    /// Period, s.
    pub period_s: f64,
    /// Full amplitude at or beyond this approach error r_d − r_s, m.
    pub full_err_m: f64,
    /// No weave at or below this approach error, m.
    pub off_err_m: f64,
    /// Look round on the spot for this long after arming, s (0: no).
    pub look_s: f64,
    /// Amplitude of the look round, deg.
    pub look_deg: f64,
}

impl Default for ScanConfig {
    fn default() -> Self {
        ScanConfig {
            enabled: true,
            amplitude_deg: 25.0,
            period_s: 4.0,
            full_err_m: 0.6,
            off_err_m: 0.25,
            look_s: 3.0,
            look_deg: 60.0,
        }
    }
}

impl Validate for ScanConfig {
    fn validate(&self, v: &mut Validator) {
        v.range("amplitude_deg", self.amplitude_deg, 0.0, 90.0);
        v.range("period_s", self.period_s, 0.1, 60.0);
        v.range("full_err_m", self.full_err_m, 0.0, 100.0);
        v.range("off_err_m", self.off_err_m, 0.0, 100.0);
        v.range("look_s", self.look_s, 0.0, 60.0);
        v.range("look_deg", self.look_deg, 0.0, 180.0);
    }
}

/// `[pilot.approach]`: velocity feedback on the range error, so the
/// approach to r_s is damped to `damping_ratio` instead of the reference
/// model's own ζ = C_v / (2 √(M k_v)) ≈ 0.36 (Table I), which overshoots.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ApproachConfig {
    /// Switch.
    pub enabled: bool,
    /// Damping ratio of the range loop, in [0.5, 3]: the range error handed
    /// on is `r_d − r_s − τ v` with `τ = (2ζ√(M k_v) − C_v)/k_v`.
    pub damping_ratio: f64,
}

impl Default for ApproachConfig {
    fn default() -> Self {
        ApproachConfig {
            enabled: true,
            damping_ratio: 1.2,
        }
    }
}

impl ApproachConfig {
    /// The lead τ = (2ζ√(M k_v) − C_v)/k_v of the velocity feedback, s
    /// (never negative: a model already damped past ζ gets none).
    pub(crate) fn lead_s(&self, robot: &RobotConfig, ctl: &ControllerConfig) -> f64 {
        let critical = 2.0 * (robot.mass_kg * ctl.k_v).sqrt();
        ((self.damping_ratio * critical - ctl.c_v) / ctl.k_v).max(0.0)
    }
}

impl Validate for ApproachConfig {
    fn validate(&self, v: &mut Validator) {
        v.range("damping_ratio", self.damping_ratio, 0.5, 3.0);
    }
}

/// `[pilot.carry]`: an estimate heard some time ago, moved into the robot
/// frame of now by odometry (`carry.rs`), and used for longer than the
/// controller's `sound_max_age_s` while the localizer gates the hops after
/// it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CarryConfig {
    /// Switch.
    pub enabled: bool,
    /// A held estimate up to this old is carried and counts as fresh, s;
    /// in [`controller.sound_max_age_s`, [`MAX_CARRY_AGE_S`]].
    pub max_age_s: f64,
}

/// The longest `[pilot.carry] max_age_s`: what the pose history holds at
/// any control rate.
pub const MAX_CARRY_AGE_S: f64 = 2.0;

impl Default for CarryConfig {
    fn default() -> Self {
        CarryConfig {
            enabled: true,
            max_age_s: 1.0,
        }
    }
}

impl Validate for CarryConfig {
    fn validate(&self, v: &mut Validator) {
        v.range("max_age_s", self.max_age_s, 0.0, MAX_CARRY_AGE_S);
    }
}

impl CarryConfig {
    /// Checks against `[controller]`: carrying must reach at least as far
    /// back as the controller's freshness limit (else a held sound would
    /// jump back uncarried while the controller still uses it).
    pub(crate) fn validate_against(&self, ctl: &ControllerConfig, v: &mut Validator) {
        if self.enabled && self.max_age_s < ctl.sound_max_age_s {
            v.error(
                "carry.max_age_s",
                format!(
                    "{} s is below controller.sound_max_age_s ({} s)",
                    self.max_age_s, ctl.sound_max_age_s
                ),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_on_and_valid_paper_switches_everything_off() {
        let d = PilotConfig::default();
        assert!(d.all_enabled());
        let mut v = Validator::default();
        d.validate(&mut v);
        assert!(v.into_errors().is_empty());
        assert_eq!(PilotConfig::improved(), d);
        let p = PilotConfig::paper();
        assert!(!p.any_enabled());
        let mut v = Validator::default();
        p.validate(&mut v);
        assert!(v.into_errors().is_empty());
        assert_eq!(p.memory.virtual_sensors, d.memory.virtual_sensors);
    }

    #[test]
    fn bad_values_are_named() {
        let mut c = PilotConfig::default();
        c.memory.duration_s = f64::NAN;
        c.memory.virtual_sensors[1].xi_deg = 100.0;
        c.front_back.decide_slope = 2.0;
        c.search.turn_bearing_deg = 0.0;
        let mut v = Validator::default();
        v.section("pilot", |v| c.validate(v));
        let keys: Vec<String> = v.into_errors().into_iter().map(|e| e.key).collect();
        assert_eq!(
            keys,
            [
                "pilot.memory.duration_s",
                "pilot.memory.virtual_sensors[1].xi_deg",
                "pilot.front_back.decide_slope",
                "pilot.search.turn_bearing_deg"
            ]
        );
    }

    #[test]
    fn steering_needs_the_memory() {
        let mut c = PilotConfig::paper();
        c.steer.enabled = true;
        let mut v = Validator::default();
        c.validate(&mut v);
        let e = v.into_errors();
        assert_eq!(e.len(), 1);
        assert_eq!(e[0].key, "steer.enabled");
    }

    #[test]
    fn each_switch_is_its_own_sub_tables_enabled() {
        // The table's names are the TOML keys, and each entry reads and
        // writes its own sub-table's switch only.
        for (i, s) in PilotConfig::SWITCHES.iter().enumerate() {
            let text = format!("[{}]\nenabled = false\n", s.name);
            let c: PilotConfig = toml::from_str(&text).unwrap();
            let mut want = PilotConfig::improved();
            (s.set)(&mut want, false);
            assert_eq!(c, want, "{}", s.name);
            for (j, t) in PilotConfig::SWITCHES.iter().enumerate() {
                assert_eq!((t.enabled)(&c), i != j, "{} read {}", t.name, s.name);
            }
        }
        let names: Vec<_> = PilotConfig::SWITCHES.iter().map(|s| s.name).collect();
        let table = toml::Value::try_from(PilotConfig::default()).unwrap();
        let keys: Vec<_> = table
            .as_table()
            .unwrap()
            .iter()
            .filter(|(k, v)| {
                v.get("enabled").is_some() && !PilotConfig::OBSERVERS.contains(&k.as_str())
            })
            .map(|(k, _)| k.as_str())
            .collect();
        let mut sorted = names.clone();
        sorted.sort_unstable();
        assert_eq!(
            keys, sorted,
            "every sub-table with a switch is in the table, or an observer"
        );
    }

    #[test]
    fn unknown_keys_are_refused() {
        assert!(toml::from_str::<PilotConfig>("[memory]\nenabeld = true\n").is_err());
        let c: PilotConfig = toml::from_str("[search]\nenabled = false\n").unwrap();
        assert!(!c.search.enabled && c.memory.enabled);
    }
}
