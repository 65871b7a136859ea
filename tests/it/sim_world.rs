//! The simulator's world, plant and sensors together: no allocation per
//! step, and the same seed gives a bit-identical closed-loop trajectory.

use phonotaxis::rt::alloc_count::count_allocations;
use phonotaxis::sim::{
    Encoders, IrArray, IrSensorPose, Plant, PlantParams, PlantState, Scenario, SimIrReading,
    SoundPaths, TapList, Vec2, World, table2::table2_cases,
};

/// Four sensors, two each side, 7 cm inside a 0.3 m body.
fn sensors() -> Vec<IrSensorPose> {
    [30f64, 75.0, -30.0, -75.0]
        .iter()
        .map(|&deg| {
            let a = deg.to_radians();
            IrSensorPose::new([0.23 * a.cos(), 0.23 * a.sin()], a)
        })
        .collect()
}

struct Rig {
    world: World,
    plant: Plant,
    ir: IrArray,
    enc: Encoders,
    paths: SoundPaths,
    readings: Vec<SimIrReading>,
    taps: [TapList; 2],
}

impl Rig {
    fn new(s: &Scenario) -> Rig {
        let world = s.world().expect("test setup is valid");
        let params = s.apply_to_plant(PlantParams::default());
        let plant = Plant::new(params, s.start_pose()).expect("test setup is valid");
        let mut ir_params = s.ir_params();
        ir_params.dropout_prob = 0.05;
        let ir = IrArray::new(&sensors(), ir_params, s.seed).expect("test setup is valid");
        let mut ep = s.encoder_params(params.motor.gear_ratio);
        ep.dropout_prob = 0.05;
        let enc = Encoders::new(ep, s.seed).expect("test setup is valid");
        let paths = SoundPaths::new(&world, s.path_params()).expect("test setup is valid");
        let n = ir.len();
        Rig {
            world,
            plant,
            ir,
            enc,
            paths,
            readings: vec![SimIrReading::default(); n],
            taps: [TapList::new(), TapList::new()],
        }
    }

    /// 10 ms of a toy loop: sound level difference and infrared steer the
    /// wheels, so sensor noise feeds back into the trajectory.
    fn tick(&mut self) -> (f64, i64) {
        let s = self.plant.state();
        let pose = s.pose;
        self.ir
            .read(&self.world, &pose, &mut self.readings)
            .expect("test setup is valid");
        let mics = [
            pose.to_world(Vec2::new(0.0, 0.15)),
            pose.to_world(Vec2::new(0.0, -0.15)),
        ];
        self.paths.compute_pair(mics, &mut self.taps);
        let level = |t: &TapList| t.as_slice().iter().map(|t| t.gain * t.gain).sum::<f64>();
        let ld = 10.0 * (level(&self.taps[0]) / level(&self.taps[1]).max(1e-30)).log10();
        let near = |r: &SimIrReading| r.distance_m.map_or(0.0, |d| (-10.0 * d).exp());
        let avoid = near(&self.readings[0]) + near(&self.readings[1])
            - near(&self.readings[2])
            - near(&self.readings[3]);
        let turn = (0.5 * ld - 20.0 * avoid).clamp(-3.0, 3.0);
        let counts = self.enc.read(s.wheel_angle_rad);
        for _ in 0..10 {
            self.plant.step([5.0 - turn, 5.0 + turn]);
        }
        let (clear, _) = self.world.clearance(pose.position(), 0.3);
        (clear, counts[0].unwrap_or(0) + counts[1].unwrap_or(0))
    }
}

fn trajectory(s: &Scenario) -> Vec<(PlantState, f64, i64)> {
    let mut rig = Rig::new(s);
    (0..1500)
        .map(|_| {
            let (c, n) = rig.tick();
            (rig.plant.state(), c, n)
        })
        .collect()
}

#[test]
fn per_step_paths_allocate_nothing() {
    for case in table2_cases().iter().step_by(4) {
        let mut rig = Rig::new(&case.scenario);
        rig.tick(); // warm-up outside the count
        let (_, n) = count_allocations(|| {
            for _ in 0..300 {
                rig.tick();
            }
        });
        assert_eq!(n, 0, "{}", case.scenario.name);
    }
}

#[test]
fn same_seed_bit_identical_trajectory() {
    let case = &table2_cases()[21]; // high obstacle, p2, σ = 0
    let a = trajectory(&case.scenario);
    let b = trajectory(&case.scenario);
    assert_eq!(a, b);
    // The loop really moves, and the noise matters: another seed differs.
    assert!(
        a.last()
            .expect("test setup is valid")
            .0
            .pose
            .position()
            .dist(Vec2::new(1.8, 1.2))
            > 0.3
    );
    let mut other = case.scenario.clone();
    other.seed += 1;
    assert_ne!(trajectory(&other), a);
}
