//! The full lockstep loop (synthesis, localizer, pilot, plant, sensors)
//! allocates nothing per step, with and without a trace.

#![allow(clippy::unwrap_used)]

use phonotaxis::config::Config;
use phonotaxis::pilot::PilotConfig;
use phonotaxis::rt::alloc_count::count_allocations;
use phonotaxis::sim::Scenario;
use phonotaxis::sim::lockstep::{Lockstep, LoopParams};
use phonotaxis::sim::scenario::AcousticsSpec;

#[test]
fn lockstep_steps_allocate_nothing() {
    for (improved, trace, navigate, name) in [
        (false, false, false, "table2-none-p1-s0"),
        (true, false, false, "table2-high-p1-s90"),
        (true, true, false, "table2-low-p3-s45"),
        // The navigation layer's plans (opt-in) too.
        (true, false, true, "table2-high-p1-s90"),
    ] {
        let mut cfg = Config {
            pilot: PilotConfig::improved_if(improved),
            ..Config::default()
        };
        cfg.map.navigate = navigate;
        let s = Scenario::builtin(name).unwrap();
        alloc_free(&cfg, &s, trace, name);
    }
    // A reverberant room (image sources and the diffuse tail).
    let mut s = Scenario::builtin("table2-high-p1-s90").unwrap();
    s.acoustics.rt60_s = Some(0.6);
    s.acoustics.room_height_m = 3.0;
    // Table II's walls reflect at 0.5; with reverberation they reflect with
    // √(1 − α), and the coefficient is refused unless left at its default.
    s.acoustics.wall_reflection_coefficient = AcousticsSpec::default().wall_reflection_coefficient;
    alloc_free(
        &Config::default(),
        &s,
        false,
        "reverberant table2-high-p1-s90",
    );
}

fn alloc_free(cfg: &Config, s: &Scenario, trace: bool, name: &str) {
    {
        let lp = LoopParams {
            trace,
            ..LoopParams::default()
        };
        let mut l = Lockstep::new(cfg, s, &lp).unwrap();
        assert!(l.step().is_none());
        // 3 s: every rate's events (audio periods, estimates, control
        // ticks, infrared reads) many times over.
        let (ended, n) = count_allocations(|| (0..3000).filter_map(|_| l.step()).count());
        assert_eq!(ended, 0, "{name} ended within 3 s");
        assert_eq!(n, 0, "{name}: {n} allocations in 3000 steps");
        if trace {
            assert!(l.trace().unwrap().samples().len() >= 600);
        }
    }
}

#[test]
fn contact_steps_allocate_nothing() {
    // The world driven into the speaker and held against it: the contact
    // path (blocked steps, the contact log, the verdict) allocates nothing.
    let mut s = Scenario::builtin("empty-room").unwrap();
    s.speaker.position_m = [1.0, 2.0];
    s.speaker.body_radius_m = 0.1;
    s.robot.position_m = [2.2, 2.0];
    s.robot.heading_deg = 180.0;
    let mut hw =
        phonotaxis::sim::Hardware::new(&Config::default(), &s, &LoopParams::default()).unwrap();
    let (contacts, n) = count_allocations(|| {
        for _ in 0..6000 {
            hw.sense_ir();
            hw.read_encoders();
            hw.advance([10.0, 10.0], |_, _| {});
        }
        hw.contact().events
    });
    assert!(contacts >= 1, "it reached the speaker");
    assert!(hw.end().is_some());
    assert_eq!(n, 0, "{n} allocations in 6000 steps with contact");
}
