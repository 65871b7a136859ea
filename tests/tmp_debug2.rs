use phonotaxis::config::Config;
use phonotaxis::sim::Scenario;
use phonotaxis::sim::lockstep::{Lockstep, LoopParams};

#[test]
#[ignore]
fn dbg_dist() {
    let mut cfg = Config::default();
    cfg.controller.k_v = 0.0;
    cfg.controller.k_phi = 0.0;
    for d in [0.45, 0.5, 0.7, 1.0, 1.5, 2.5] {
        for bdeg in [0.0, 40.0] {
            let mut s = Scenario::builtin("empty-room").unwrap();
            s.speaker.position_m = [1.0, 2.0];
            s.speaker.body_radius_m = 0.1;
            let b: f64 = f64::to_radians(bdeg);
            s.robot.position_m = [1.0 + d, 2.0];
            s.robot.heading_deg = 180.0 + bdeg;
            let _ = b;
            let mut l = Lockstep::new(&cfg, &s, &LoopParams::default()).unwrap();
            let mut v = Vec::new();
            for _ in 0..2000 {
                l.step();
                if let Some(e) = l.onboard().estimate() {
                    v.push((e.distance_m.unwrap_or(f64::NAN), e.bearing_rad, e.level_db));
                }
            }
            let n = v.len() as f64;
            let md = v.iter().map(|x| x.0).sum::<f64>() / n;
            let ml = v.iter().map(|x| x.2).sum::<f64>() / n;
            let mb = v.iter().map(|x| x.1).sum::<f64>() / n;
            eprintln!(
                "d {d} bearing {bdeg}: est dist {md:.3} level {ml:.2} bearing {:.1}",
                mb.to_degrees()
            );
        }
    }
}
