use super::*;
use proptest::prelude::*;

fn err(text: &str) -> String {
    Scenario::from_toml(text, "t.toml").unwrap_err().to_string()
}

#[test]
fn shipped_scenarios_load_and_build() {
    for name in ["empty-room", "fig4-wall", "table2"] {
        let s = Scenario::builtin(name).unwrap();
        assert_eq!(s.name, name);
        let w = s.world().unwrap();
        s.check_start(&w, 0.3).unwrap();
    }
    let t = Scenario::builtin("table2").unwrap();
    assert_eq!(t.speaker.position_m, [0.0, 0.0]);
    assert_eq!(t.obstacles.len(), 1);
    assert!(t.acoustics.reflections);
    // The files on disk are the embedded ones.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/scenarios");
    let mut n = 0;
    for e in std::fs::read_dir(dir).unwrap() {
        let path = e.unwrap().path();
        let s = Scenario::from_file(&path).unwrap();
        assert_eq!(Scenario::builtin(&s.name).unwrap(), s, "{}", path.display());
        n += 1;
    }
    assert_eq!(n, 3);
}

#[test]
fn empty_document_is_the_default_and_valid() {
    let s = Scenario::from_toml("", "empty").unwrap();
    assert_eq!(s, Scenario::default());
    s.world().unwrap();
}

#[test]
fn builtin_names_resolve_and_unknown_lists_them() {
    let names = Scenario::builtin_names();
    assert_eq!(names.len(), 3 + 27);
    let c = Scenario::builtin("table2-high-p3-s45").unwrap();
    assert_eq!(c.obstacles[0].kind, ObstacleKind::High);
    assert_eq!(c.robot.position_m, [1.8, 0.6]);
    assert_eq!(c.robot.heading_deg, 135.0);
    let e = Scenario::builtin("nope").unwrap_err().to_string();
    assert!(e.contains("nope") && e.contains("table2-low-p1-s0"), "{e}");
}

#[test]
fn unknown_key_is_named_with_its_line() {
    let e = err("name = \"x\"\n[speaker]\nlevel_db = 70.0\nlevel_dB = 80.0\n");
    assert!(e.contains("level_dB") && e.contains("t.toml:4"), "{e}");
    let e = err(
        "[[obstacles]]\nkind = \"low\"\nrect = { center_m = [1,1], size_m = [1,1], angel_deg = 3 }\n",
    );
    assert!(e.contains("angel_deg") && e.contains("t.toml:3"), "{e}");
}

#[test]
fn wrong_type_and_bad_kind_are_named() {
    let e = err("\n[robot]\nheading_deg = \"north\"\n");
    assert!(
        e.contains("robot.heading_deg") && e.contains("t.toml:3"),
        "{e}"
    );
    let e = err("[[obstacles]]\nkind = \"medium\"\nvertices_m = [[1,1],[2,1],[2,2]]\n");
    assert!(
        e.contains("obstacles[0].kind") && e.contains("t.toml:2"),
        "{e}"
    );
}

#[test]
fn out_of_range_values_are_named_with_their_lines() {
    let e = err("timeout_s = -1.0\n[sensors]\nir_dropout_prob = 1.5\n");
    assert!(e.contains("t.toml:1: timeout_s"), "{e}");
    assert!(e.contains("t.toml:3: sensors.ir_dropout_prob"), "{e}");
    let e = err("[plant]\nwheel_radius_scale = [1.0, 0.1]\n");
    assert!(e.contains("plant.wheel_radius_scale[1]"), "{e}");
}

#[test]
fn bad_geometry_is_named_with_its_key() {
    // A bow-tie obstacle.
    let e = err(concat!(
        "[speaker]\nposition_m = [0.5, 0.5]\n",
        "[[obstacles]]\nkind = \"high\"\nvertices_m = [[1,1],[3,3],[3,1],[1,2]]\n",
    ));
    assert!(
        e.contains("t.toml:5: obstacles[0].vertices_m") && e.contains("not simple"),
        "{e}"
    );
    // Both shapes given.
    let e = err(
        "[[obstacles]]\nvertices_m = [[1,1],[2,1],[2,2]]\nrect = { center_m = [1,1], size_m = [1,1] }\n",
    );
    assert!(e.contains("exactly one"), "{e}");
    // Neither.
    let e = err("[[obstacles]]\nkind = \"low\"\n");
    assert!(e.contains("obstacles[0].vertices_m"), "{e}");
    // Outside the room.
    let e = err("[[obstacles]]\nrect = { center_m = [3.9, 2], size_m = [1,1] }\n");
    assert!(
        e.contains("obstacles[0].rect") && e.contains("not inside the room"),
        "{e}"
    );
    // Speaker inside an obstacle; start inside an obstacle.
    let e = err("[[obstacles]]\nrect = { center_m = [1, 1], size_m = [0.5, 0.5] }\n");
    assert!(
        e.contains("speaker.position_m") && e.contains("obstacles[0].rect"),
        "{e}"
    );
    let e = err("[[obstacles]]\nrect = { center_m = [3, 3], size_m = [0.5, 0.5] }\n");
    assert!(e.contains("robot.position_m"), "{e}");
    // Room not a polygon; start outside it.
    let e = err("[room]\nwalls_m = [[0,0],[1,0]]\n");
    assert!(e.contains("t.toml:2: room.walls_m"), "{e}");
    let e = err("[robot]\nposition_m = [5.0, 1.0]\n");
    assert!(e.contains("t.toml:2: robot.position_m"), "{e}");
    let e = err("[speaker]\nposition_m = [nan, 1.0]\n");
    assert!(e.contains("speaker.position_m"), "{e}");
}

#[test]
fn round_trips_through_toml() {
    for c in crate::sim::table2::table2_cases() {
        let back = Scenario::from_toml(&c.scenario.to_toml(), "rt").unwrap();
        assert_eq!(back, c.scenario);
    }
    let mut s = Scenario::default();
    s.success.target_distance_m = Some(0.6);
    s.obstacles.push(ObstacleSpec {
        name: "tri".into(),
        kind: ObstacleKind::High,
        vertices_m: vec![[2.0, 1.0], [3.0, 1.0], [2.5, 2.0]],
        rect: None,
    });
    assert_eq!(Scenario::from_toml(&s.to_toml(), "rt").unwrap(), s);
}

#[test]
fn success_criteria() {
    let c = SuccessCriteria::default();
    let spk = Vec2::new(0.0, 0.0);
    let west = std::f64::consts::PI;
    // 0.5 m east of the speaker, facing west: in both bands for r_s = 0.5.
    assert!(c.in_band(&Pose::new(0.5, 0.0, west), spk, 0.5));
    assert!(c.entered(&Pose::new(0.5, 0.0, west), spk, 0.5));
    // 0.59 m, heading off by 9°: settled band.
    let h = west + 9f64.to_radians();
    assert!(c.in_band(&Pose::new(0.59, 0.0, h), spk, 0.5));
    // 0.64 m, heading off by 14°: only the first-entry band.
    let h = west + 14f64.to_radians();
    assert!(!c.in_band(&Pose::new(0.64, 0.0, h), spk, 0.5));
    assert!(c.entered(&Pose::new(0.64, 0.0, h), spk, 0.5));
    // Too far, or facing away by 16°: neither.
    assert!(!c.entered(&Pose::new(0.66, 0.0, west), spk, 0.5));
    let h = west - 16f64.to_radians();
    assert!(!c.entered(&Pose::new(0.5, 0.0, h), spk, 0.5));
    // Inside r_s by more than the tolerance is not settled either.
    assert!(!c.in_band(&Pose::new(0.39, 0.0, west), spk, 0.5));
    // The scenario's own target wins.
    let own = SuccessCriteria {
        target_distance_m: Some(1.0),
        ..c
    };
    assert!(!own.in_band(&Pose::new(0.5, 0.0, west), spk, 0.5));
    assert!(own.in_band(&Pose::new(1.0, 0.0, west), spk, 0.5));
}

#[test]
fn settings_map_onto_the_simulator_types() {
    let text = concat!(
        "[sensors]\nir_noise = false\nir_dropout_prob = 0.1\nir_beam_half_angle_deg = 2.0\n",
        "encoder_dropout_prob = 0.05\n",
        "[acoustics]\nreflections = true\ndiffraction_freq_hz = 500.0\n",
        "[plant]\nmass_scale = 1.2\nwheel_radius_scale = [1.01, 0.99]\n",
        "disturbance_force_n = [1.0, -2.0]\ndisturbance_torque_nm = 0.5\n",
        "[robot]\nheading_deg = 270.0\n",
    );
    let s = Scenario::from_toml(text, "t").unwrap();
    let ir = s.ir_params();
    assert!(!ir.noise && ir.dropout_prob == 0.1);
    assert!((ir.beam_half_angle_rad - 2f64.to_radians()).abs() < 1e-15);
    assert_eq!(s.encoder_params(43.0).dropout_prob, 0.05);
    let pp = s.path_params();
    assert!(pp.reflections && pp.diffraction_freq_hz == 500.0);
    let plant = s.apply_to_plant(PlantParams::default());
    assert_eq!(plant.model_error.mass_scale, 1.2);
    assert_eq!(plant.model_error.wheel_radius_scale, [1.01, 0.99]);
    assert_eq!(plant.disturbance.force_n, [1.0, -2.0]);
    assert_eq!(plant.mass_kg, 9.6);
    assert!((s.start_pose().heading_rad + std::f64::consts::FRAC_PI_2).abs() < 1e-12);
}

#[test]
fn start_overlap_is_reported() {
    let s = Scenario::from_toml("[robot]\nposition_m = [3.8, 2.0]\n", "t").unwrap();
    let w = s.world().unwrap();
    let e = s.check_start(&w, 0.3).unwrap_err().to_string();
    assert!(e.contains("overlaps"), "{e}");
}

proptest! {
    #[test]
    fn any_text_gives_ok_or_error_never_a_panic(text in "\\PC{0,200}") {
        let _ = Scenario::from_toml(&text, "fuzz");
    }

    #[test]
    fn any_accepted_scenario_builds_its_world(
        x0 in -5.0f64..5.0, y0 in -5.0f64..5.0, w in -1.0f64..8.0, h in -1.0f64..8.0,
        sx in -2.0f64..8.0, sy in -2.0f64..8.0, ox in -2.0f64..8.0, oy in -2.0f64..8.0,
        ol in -0.5f64..3.0, od in -0.5f64..3.0, angle in -400.0f64..400.0,
        rx in -2.0f64..8.0, ry in -2.0f64..8.0, high in any::<bool>(),
    ) {
        let text = format!(
            "[room]\nwalls_m = [[{x0}, {y0}], [{x1}, {y0}], [{x1}, {y1}], [{x0}, {y1}]]\n\
             [speaker]\nposition_m = [{sx}, {sy}]\n\
             [robot]\nposition_m = [{rx}, {ry}]\n\
             [[obstacles]]\nkind = \"{kind}\"\n\
             rect = {{ center_m = [{ox}, {oy}], size_m = [{ol}, {od}], angle_deg = {angle} }}\n",
            x1 = x0 + w, y1 = y0 + h, kind = if high { "high" } else { "low" },
        );
        if let Ok(s) = Scenario::from_toml(&text, "prop") {
            let world = s.world();
            prop_assert!(world.is_ok(), "{text}\n{world:?}");
        }
    }
}
