use phonotaxis::config::Config;
use phonotaxis::pilot::PilotConfig;
use phonotaxis::sim::lockstep::{Lockstep, LoopParams};
use phonotaxis::sim::random::{RandomParams, random_scenario};

#[test]
#[ignore]
fn dbg() {
    let name = std::env::var("CASE").unwrap_or("154".into());
    let t_stop: f64 = std::env::var("T")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5.4);
    let mut cfg = Config::default();
    cfg.pilot = PilotConfig::improved();
    let s = random_scenario(
        1,
        name.parse().unwrap(),
        &RandomParams {
            body_radius_m: 0.32,
            ..Default::default()
        },
    );
    let mut l = Lockstep::new(&cfg, &s, &LoopParams::default()).unwrap();
    while l.now().as_secs_f64() < t_stop {
        if l.step().is_some() {
            break;
        }
    }
    let st = l.plant().state();
    eprintln!("pose {:?}", st.pose);
    let p = l.onboard().pilot();
    let status = p.status();
    eprintln!("status {:?}", status);
    let odom = status.odom;
    for (x, y) in p.memory().points() {
        let (rx, ry) = odom.to_robot(x, y);
        eprintln!(
            "pt robot ({:.3},{:.3}) rho {:.3} ang {:.1}",
            rx,
            ry,
            rx.hypot(ry),
            ry.atan2(rx).to_degrees()
        );
    }
}
