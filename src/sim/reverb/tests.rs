use super::*;

fn rect_walls() -> Vec<[f64; 2]> {
    vec![[0.0, 0.0], [6.0, 0.0], [6.0, 5.0], [0.0, 5.0]]
}

fn polygon(w: &[[f64; 2]]) -> Polygon {
    Polygon::new(w.iter().map(|&p| Vec2::from_array(p)).collect()).unwrap()
}

fn spec() -> AcousticsSpec {
    AcousticsSpec {
        room_height_m: 3.0,
        ..AcousticsSpec::default()
    }
}

#[test]
fn off_without_rt60_or_absorption() {
    let w = rect_walls();
    assert_eq!(
        RoomAcoustics::from_spec(&spec(), &w, &polygon(&w)),
        Ok(None)
    );
}

#[test]
fn rt60_gives_sabines_absorption_on_every_wall() {
    let w = rect_walls();
    let s = AcousticsSpec {
        rt60_s: Some(0.6),
        ..spec()
    };
    let r = RoomAcoustics::from_spec(&s, &w, &polygon(&w))
        .unwrap()
        .unwrap();
    assert!((r.volume_m3 - 90.0).abs() < 1e-9 && (r.surface_m2 - 126.0).abs() < 1e-9);
    assert!((r.alpha_mean - 0.1925).abs() < 1e-3, "{}", r.alpha_mean);
    for b in &r.wall_betas {
        assert!((b - (1.0 - r.alpha_mean).sqrt()).abs() < 1e-12);
    }
}

#[test]
fn absorption_per_wall_follows_the_written_order_whatever_the_winding() {
    // Clockwise as written: the polygon reverses it.
    let w: Vec<[f64; 2]> = rect_walls().into_iter().rev().collect();
    let s = AcousticsSpec {
        wall_absorption: Some(vec![0.1, 0.2, 0.3, 0.4]),
        ..spec()
    };
    let room = polygon(&w);
    let r = RoomAcoustics::from_spec(&s, &w, &room).unwrap().unwrap();
    for (j, e) in room.edges().enumerate() {
        let i = written_wall(&w, e.a, e.b).unwrap();
        let a: f64 = [0.1, 0.2, 0.3, 0.4][i];
        assert!((r.wall_betas[j] - (1.0 - a).sqrt()).abs() < 1e-12);
    }
    // Mean weighted by length: as written, walls 0 and 2 are 6 m, 1 and 3
    // are 5 m.
    let mean = (0.1 * 6.0 + 0.2 * 5.0 + 0.3 * 6.0 + 0.4 * 5.0) / 22.0;
    assert!((r.alpha_mean - mean).abs() < 1e-12);
    let sabine = 24.0 * std::f64::consts::LN_10 * 90.0 / (343.0 * 126.0 * mean);
    assert!((r.rt60_s - sabine).abs() < 1e-9);
}

#[test]
fn implausible_values_name_their_key() {
    let w = rect_walls();
    let room = polygon(&w);
    let cases: Vec<(AcousticsSpec, &str)> = vec![
        (
            AcousticsSpec {
                rt60_s: Some(0.0),
                ..spec()
            },
            "acoustics.rt60_s",
        ),
        (
            AcousticsSpec {
                rt60_s: Some(-1.0),
                ..spec()
            },
            "acoustics.rt60_s",
        ),
        (
            AcousticsSpec {
                rt60_s: Some(f64::NAN),
                ..spec()
            },
            "acoustics.rt60_s",
        ),
        // Needs a mean absorption below 0.01 in this room.
        (
            AcousticsSpec {
                rt60_s: Some(30.0),
                ..spec()
            },
            "acoustics.rt60_s",
        ),
        (
            AcousticsSpec {
                wall_absorption: Some(vec![0.2, 1.5, 0.2, 0.2]),
                ..spec()
            },
            "acoustics.wall_absorption",
        ),
        (
            AcousticsSpec {
                wall_absorption: Some(vec![0.2, 0.2]),
                ..spec()
            },
            "acoustics.wall_absorption",
        ),
        (
            AcousticsSpec {
                wall_absorption: Some(vec![0.0; 4]),
                ..spec()
            },
            "acoustics.wall_absorption",
        ),
        (
            AcousticsSpec {
                rt60_s: Some(0.5),
                max_order: 3,
                ..spec()
            },
            "acoustics.max_order",
        ),
        (
            AcousticsSpec {
                rt60_s: Some(0.5),
                wall_reflection_coefficient: 0.5,
                ..spec()
            },
            "acoustics.wall_reflection_coefficient",
        ),
        (
            AcousticsSpec {
                rt60_s: Some(0.5),
                max_order: 0,
                ..spec()
            },
            "acoustics.max_order",
        ),
        (
            AcousticsSpec {
                rt60_s: Some(0.5),
                room_height_m: 0.2,
                ..spec()
            },
            "acoustics.room_height_m",
        ),
    ];
    for (s, key) in cases {
        let (got, msg) = RoomAcoustics::from_spec(&s, &w, &room).unwrap_err();
        assert_eq!(got, key, "{s:?}: {msg}");
    }
    // Order 2 fits a rectangle (16 images), not a hexagon (36).
    let ok = AcousticsSpec {
        rt60_s: Some(0.5),
        max_order: 2,
        ..spec()
    };
    assert!(RoomAcoustics::from_spec(&ok, &w, &room).is_ok());
    let hex: Vec<[f64; 2]> = (0..6)
        .map(|k| {
            let a = f64::from(k) * std::f64::consts::PI / 3.0;
            [3.0 + 3.0 * a.cos(), 3.0 + 3.0 * a.sin()]
        })
        .collect();
    let (key, _) = RoomAcoustics::from_spec(&ok, &hex, &polygon(&hex)).unwrap_err();
    assert_eq!(key, "acoustics.max_order");
}
