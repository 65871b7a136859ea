//! `Controller::step` and the mode changes allocate nothing.

use phonotaxis::controller::{
    Controller, ControllerConfig, Inputs, IrMeasurement, Params, RobotConfig, SoundInput,
};
use phonotaxis::rt::alloc_count::count_allocations;

#[test]
fn control_steps_do_not_allocate() {
    // The counter is live in this test binary.
    let (_, one) = count_allocations(|| std::hint::black_box(Vec::<u8>::with_capacity(8)));
    assert_eq!(one, 1);
    let robot = RobotConfig::default();
    let mut c = Controller::new(&robot, &ControllerConfig::default()).unwrap();
    let slow = Params::new(
        &robot,
        &ControllerConfig {
            wheel_speed_max_radps: 5.0,
            ..ControllerConfig::default()
        },
    )
    .unwrap();
    let (steps, n) = count_allocations(|| {
        c.arm();
        let mut steps = 0u32;
        for k in 0..20_000u32 {
            let t = f64::from(k) * 0.005;
            let mut i = Inputs {
                sound: SoundInput {
                    bearing_rad: (0.3 * t).sin(),
                    distance_m: if k % 7 == 0 {
                        None
                    } else {
                        Some(1.0 + t.cos())
                    },
                    valid: k % 500 < 400,
                    age_s: f64::from(k % 13) * 0.05,
                },
                ..Inputs::clear()
            };
            i.ir[k as usize % 4] = IrMeasurement::at(0.05 + 0.1 * f64::from(k % 9));
            if k % 11 == 0 {
                i.ir[1] = IrMeasurement::missing();
            }
            if k % 3001 == 0 {
                i.sound.bearing_rad = f64::NAN; // fault path
            }
            let o = c.step(&i, 0.005);
            std::hint::black_box(o);
            match k % 4000 {
                1000 => c.command_stop(),
                1500 | 3001..=3002 => c.arm(),
                2000 => c.set_params(slow),
                2500 => c.estop(),
                3500 => c.reset(),
                _ => {}
            }
            steps += 1;
        }
        steps
    });
    assert_eq!(steps, 20_000);
    assert_eq!(n, 0, "{n} allocations in 20 000 steps");
}
