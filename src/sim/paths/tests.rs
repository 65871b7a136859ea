use super::*;
use crate::sim::world::{Obstacle, Speaker};

fn spk(x: f64, y: f64) -> Speaker {
    Speaker {
        position: Vec2::new(x, y),
        level_db: 80.0,
        body_radius_m: 0.0,
    }
}

/// 10 × 10 room, speaker at (2, 5), a thin wall x ∈ [4.9, 5.1], y ∈ [3, 7].
fn walled(kind: ObstacleKind) -> World {
    World::new(
        Polygon::rect(0.0, 0.0, 10.0, 10.0).unwrap(),
        vec![Obstacle {
            kind,
            polygon: Polygon::rect(4.9, 3.0, 5.1, 7.0).unwrap(),
        }],
        spk(2.0, 5.0),
    )
    .unwrap()
}

fn taps(w: &World, params: PathParams, mic: Vec2) -> TapList {
    let p = SoundPaths::new(w, params).unwrap();
    let mut out = TapList::new();
    p.compute(mic, &mut out);
    out
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn direct_path_when_clear() {
    let w = walled(ObstacleKind::High);
    // Above the wall: clear line (at x = 4.9 it is at y ≈ 8.3).
    let m = Vec2::new(6.0, 9.5);
    let t = taps(&w, PathParams::default(), m);
    assert_eq!(t.len(), 1);
    let tap = t.as_slice()[0];
    assert_eq!(tap.kind, TapKind::Direct);
    let d = Vec2::new(2.0, 5.0).dist(m);
    assert!(close(tap.length_m, d, 1e-12));
    assert!(close(tap.gain, 1.0 / d, 1e-12));
    assert_eq!(tap.excess_m, 0.0);
}

#[test]
fn low_obstacle_does_not_block_sound() {
    let w = walled(ObstacleKind::Low);
    let t = taps(&w, PathParams::default(), Vec2::new(8.0, 5.0));
    assert_eq!(t.len(), 1);
    assert_eq!(t.as_slice()[0].kind, TapKind::Direct);
    assert!(close(t.as_slice()[0].length_m, 6.0, 1e-12));
}

#[test]
fn high_wall_gives_paths_around_both_ends() {
    let w = walled(ObstacleKind::High);
    // Symmetric: both ways round are equally long.
    let t = taps(&w, PathParams::default(), Vec2::new(8.0, 5.0));
    assert_eq!(t.len(), 2);
    let leg = (2.9f64 * 2.9 + 4.0).sqrt();
    for tap in t.as_slice() {
        assert_eq!(tap.kind, TapKind::Diffracted);
        assert!(
            close(tap.length_m, 2.0 * leg + 0.2, 1e-9),
            "{}",
            tap.length_m
        );
        assert!(close(tap.excess_m, 2.0 * leg + 0.2 - 6.0, 1e-9));
        // Loss as Maekawa says at 1 kHz, relative to the direct distance.
        let n = fresnel_number(tap.excess_m, 0.343);
        let want = 10f64.powf(-maekawa_loss_db(n, 25.0) / 20.0) / 6.0;
        assert!(close(tap.gain, want, 1e-12));
        assert!(tap.gain < 1.0 / 6.0);
    }
    // Asymmetric: the top way is shorter and comes first.
    let m = Vec2::new(8.0, 6.0);
    let t = taps(&w, PathParams::default(), m);
    assert_eq!(t.len(), 2);
    let top = leg + 0.2 + (2.9f64 * 2.9 + 1.0).sqrt();
    let bottom = leg + 0.2 + (2.9f64 * 2.9 + 9.0).sqrt();
    assert!(close(t.as_slice()[0].length_m, top, 1e-9));
    assert!(close(t.as_slice()[1].length_m, bottom, 1e-9));
    assert!(t.as_slice()[0].gain > t.as_slice()[1].gain);
    // Only the shortest when asked.
    let one = PathParams {
        both_sides: false,
        ..PathParams::default()
    };
    let t = taps(&w, one, m);
    assert_eq!(t.len(), 1);
    assert!(close(t.as_slice()[0].length_m, top, 1e-9));
}

#[test]
fn route_bends_round_the_corners_and_matches_the_tap() {
    let w = walled(ObstacleKind::High);
    let p = SoundPaths::new(&w, PathParams::default()).unwrap();
    let m = Vec2::new(8.0, 6.0);
    let r = p.route(m);
    assert_eq!(
        r,
        vec![
            Vec2::new(2.0, 5.0),
            Vec2::new(4.9, 7.0),
            Vec2::new(5.1, 7.0),
            m
        ]
    );
    // Every leg is clear of the wall, and the length is the first tap's.
    for leg in r.windows(2) {
        assert!(w.line_of_sight(leg[0], leg[1], Medium::Sound));
    }
    let len: f64 = r.windows(2).map(|l| l[0].dist(l[1])).sum();
    let mut out = TapList::new();
    p.compute(m, &mut out);
    assert!(close(len, out.as_slice()[0].length_m, 1e-12));
    assert_eq!(p.route(Vec2::new(6.0, 9.5)).len(), 2);
    assert!(p.route(Vec2::new(5.0, 5.0)).is_empty());
}

#[test]
fn diffracted_paths_never_cut_through_the_wall() {
    // Grid of microphones behind the wall: every tap equals the analytic
    // shortest way round its side (two corners each), never the straight line.
    let w = walled(ObstacleKind::High);
    let p = SoundPaths::new(&w, PathParams::default()).unwrap();
    let s = Vec2::new(2.0, 5.0);
    let mut out = TapList::new();
    for ix in 0..=12 {
        for iy in 0..=12 {
            let m = Vec2::new(5.5 + 0.3 * f64::from(ix), 3.6 + 0.2 * f64::from(iy));
            p.compute(m, &mut out);
            let top = s.dist(Vec2::new(4.9, 7.0)) + 0.2 + Vec2::new(5.1, 7.0).dist(m);
            let bottom = s.dist(Vec2::new(4.9, 3.0)) + 0.2 + Vec2::new(5.1, 3.0).dist(m);
            let (lo, hi) = (top.min(bottom), top.max(bottom));
            let t = out.as_slice();
            assert_eq!(t.len(), 2, "{m:?}");
            assert!(t.iter().all(|t| t.kind == TapKind::Diffracted));
            assert!(
                close(t[0].length_m, lo, 1e-9),
                "{m:?} {} {lo}",
                t[0].length_m
            );
            assert!(close(t[1].length_m, hi, 1e-9), "{m:?}");
            assert!(t[0].length_m > s.dist(m));
        }
    }
}

#[test]
fn maekawa_is_monotonic_and_anchored() {
    let mut prev = -1.0;
    for i in 0..=20_000 {
        let n = -1.0 + f64::from(i) * 0.01;
        let l = maekawa_loss_db(n, 25.0);
        assert!(l >= prev, "n = {n}");
        assert!((0.0..=25.0).contains(&l));
        prev = l;
    }
    assert_eq!(maekawa_loss_db(-0.5, 25.0), 0.0);
    assert!(close(
        maekawa_loss_db(0.0, 25.0),
        10.0 * 3f64.log10(),
        1e-12
    ));
    assert!(close(
        maekawa_loss_db(1.0, 25.0),
        10.0 * 23f64.log10(),
        1e-12
    ));
    assert_eq!(maekawa_loss_db(1e6, 25.0), 25.0);
    assert_eq!(maekawa_loss_db(f64::NAN, 25.0), 25.0);
    // Larger excess path, larger loss, through the tap gains: walking from
    // just under the shadow edge (at x = 8 it is at y ≈ 9.1) down towards
    // the wall's middle lengthens the way over the top.
    let w = walled(ObstacleKind::High);
    let p = SoundPaths::new(&w, PathParams::default()).unwrap();
    let mut out = TapList::new();
    let mut last_loss_db = -1.0;
    for k in 0..18 {
        let m = Vec2::new(8.0, 6.9 - 0.1 * f64::from(k));
        p.compute(m, &mut out);
        let t = out.as_slice()[0];
        let loss_db = -20.0 * (t.gain * s_dist(m)).log10();
        assert!(
            loss_db > last_loss_db,
            "{m:?}: {loss_db} after {last_loss_db}"
        );
        last_loss_db = loss_db;
    }
}

fn s_dist(m: Vec2) -> f64 {
    Vec2::new(2.0, 5.0).dist(m)
}

#[test]
fn level_is_continuous_across_the_shadow_boundary() {
    // Walk a microphone across the line through the speaker and the wall's
    // top-left corner (4.9, 7); far behind the wall. The strongest tap's
    // level must not jump.
    let w = walled(ObstacleKind::High);
    let p = SoundPaths::new(&w, PathParams::default()).unwrap();
    let mut out = TapList::new();
    let s = Vec2::new(2.0, 5.0);
    let corner = Vec2::new(4.9, 7.0);
    let dir = corner - s;
    let x = 9.0;
    let y_boundary = s.y + dir.y / dir.x * (x - s.x);
    let mut prev: Option<(f64, f64)> = None;
    let mut saw_direct = false;
    let mut saw_diffracted = false;
    for k in -200..=200 {
        let m = Vec2::new(x, y_boundary + f64::from(k) * 1e-4);
        p.compute(m, &mut out);
        let strongest = out.as_slice().iter().map(|t| t.gain).fold(0.0, f64::max);
        let len = out.as_slice()[0].length_m;
        match out.as_slice()[0].kind {
            TapKind::Direct => saw_direct = true,
            TapKind::Diffracted => saw_diffracted = true,
            TapKind::Reflected { .. } => unreachable!(),
        }
        let db = 20.0 * strongest.log10();
        if let Some((pdb, plen)) = prev {
            assert!((db - pdb).abs() < 0.3, "jump of {} dB at {k}", db - pdb);
            assert!((len - plen).abs() < 1e-3);
        }
        prev = Some((db, len));
    }
    assert!(saw_direct && saw_diffracted);
}

#[test]
fn first_order_reflections_in_an_empty_room() {
    let w = World::new(
        Polygon::rect(0.0, 0.0, 4.0, 3.0).unwrap(),
        vec![],
        spk(1.0, 1.0),
    )
    .unwrap();
    let params = PathParams {
        reflections: true,
        ..PathParams::default()
    };
    let t = taps(&w, params, Vec2::new(3.0, 1.0));
    assert_eq!(t.len(), 5);
    let t = t.as_slice();
    assert_eq!(t[0].kind, TapKind::Direct);
    assert!(close(t[0].length_m, 2.0, 1e-12));
    // Edges of the CCW rectangle: 0 bottom (y=0), 1 right (x=4), 2 top
    // (y=3), 3 left (x=0). Images: (1,−1), (7,1), (1,5), (−1,1).
    let want = [8f64.sqrt(), 4.0, 20f64.sqrt(), 4.0];
    for (wall, &len) in want.iter().enumerate() {
        let tap = t
            .iter()
            .find(|t| t.kind == TapKind::Reflected { wall, order: 1 })
            .unwrap();
        assert!(close(tap.length_m, len, 1e-12), "wall {wall}");
        assert!(close(tap.gain, 0.7 / len, 1e-12));
    }
}

#[test]
fn second_order_images_of_a_rectangle_are_its_lattice_images() {
    // In an empty rectangle every image of order ≤ 2 is seen from inside:
    // 4 first-order and 8 distinct second-order images (each corner image
    // is reached by one of its two wall orders), at the lattice positions
    // (±x + 2mW, ±y + 2nH), with β per reflection.
    let (wx, hy) = (4.0, 3.0);
    let w = World::new(
        Polygon::rect(0.0, 0.0, wx, hy).unwrap(),
        vec![],
        spk(1.0, 1.0),
    )
    .unwrap();
    let params = PathParams {
        reflections: true,
        max_order: 2,
        ..PathParams::default()
    };
    let mic = Vec2::new(3.0, 1.8);
    let t = taps(&w, params, mic);
    let refl: Vec<&Tap> = t
        .as_slice()
        .iter()
        .filter(|t| matches!(t.kind, TapKind::Reflected { .. }))
        .collect();
    // The lattice images of order 1 and 2 (reflections = |i| + |j| counted
    // per axis), from the image formula of a rectangle.
    let mut want = Vec::new();
    for (ix, jy) in [
        (-1i32, 0i32),
        (1, 0),
        (0, -1),
        (0, 1),
        (-2, 0),
        (2, 0),
        (0, -2),
        (0, 2),
        (-1, -1),
        (-1, 1),
        (1, -1),
        (1, 1),
    ] {
        let axis = |k: i32, s: f64, l: f64| -> f64 {
            // k reflections towards +k's wall side: images s·(−1)^k + ...
            match k {
                0 => s,
                1 => 2.0 * l - s,
                -1 => -s,
                2 => 2.0 * l + s,
                -2 => s - 2.0 * l,
                _ => unreachable!(),
            }
        };
        let p = Vec2::new(axis(ix, 1.0, wx), axis(jy, 1.0, hy));
        let order = ix.unsigned_abs() + jy.unsigned_abs();
        want.push((
            p.dist(mic),
            0.7f64.powi(order as i32) / p.dist(mic),
            order as usize,
        ));
    }
    assert_eq!(refl.len(), want.len(), "{refl:?}");
    for (len, gain, order) in want {
        let tap = refl
            .iter()
            .find(|t| close(t.length_m, len, 1e-9))
            .unwrap_or_else(|| panic!("no tap of length {len}"));
        assert!(
            close(tap.gain, gain, 1e-12),
            "{len}: {} vs {gain}",
            tap.gain
        );
        assert!(matches!(tap.kind, TapKind::Reflected { order: o, .. } if o == order));
    }
    // Order 1 of the same room gives exactly the first-order taps.
    let first = taps(
        &w,
        PathParams {
            max_order: 1,
            ..params
        },
        mic,
    );
    assert_eq!(first.len(), 1 + 4);
}

#[test]
fn image_counts_bound_the_order() {
    assert_eq!(image_count(4, 1), 4);
    assert_eq!(image_count(4, 2), 16);
    assert_eq!(image_count(6, 2), 36);
    let w = World::new(
        Polygon::rect(0.0, 0.0, 4.0, 3.0).unwrap(),
        vec![],
        spk(1.0, 1.0),
    )
    .unwrap();
    let p = PathParams {
        reflections: true,
        max_order: 3,
        ..PathParams::default()
    };
    let e = SoundPaths::new(&w, p).unwrap_err().to_string();
    assert!(
        e.contains("max_order") && e.contains("52 image sources"),
        "{e}"
    );
}

#[test]
fn reflection_blocked_by_a_high_obstacle_is_dropped() {
    let box_ = |kind| Obstacle {
        kind,
        // Sits on the floor reflection's way down: the point (2, 0) region.
        polygon: Polygon::rect(1.2, 0.1, 1.8, 0.6).unwrap(),
    };
    let params = PathParams {
        reflections: true,
        ..PathParams::default()
    };
    for (kind, want) in [(ObstacleKind::Low, true), (ObstacleKind::High, false)] {
        let w = World::new(
            Polygon::rect(0.0, 0.0, 4.0, 3.0).unwrap(),
            vec![box_(kind)],
            spk(1.0, 1.0),
        )
        .unwrap();
        let t = taps(&w, params, Vec2::new(3.0, 1.0));
        let has_floor = t
            .as_slice()
            .iter()
            .any(|t| t.kind == TapKind::Reflected { wall: 0, order: 1 });
        assert_eq!(has_floor, want, "{kind:?}");
    }
}

#[test]
fn sound_turns_the_reflex_corner_of_an_l_shaped_room() {
    // L shape: the square [0,4]² minus [2,4]×[2,4]; reflex corner (2, 2).
    let room = Polygon::new(vec![
        Vec2::new(0.0, 0.0),
        Vec2::new(4.0, 0.0),
        Vec2::new(4.0, 2.0),
        Vec2::new(2.0, 2.0),
        Vec2::new(2.0, 4.0),
        Vec2::new(0.0, 4.0),
    ])
    .unwrap();
    let w = World::new(room, vec![], spk(3.5, 1.0)).unwrap();
    let p = SoundPaths::new(&w, PathParams::default()).unwrap();
    assert_eq!(p.nodes(), &[Vec2::new(2.0, 2.0)]);
    let mut out = TapList::new();
    let m = Vec2::new(1.0, 3.5);
    p.compute(m, &mut out);
    assert_eq!(out.len(), 1);
    let want = Vec2::new(3.5, 1.0).dist(Vec2::new(2.0, 2.0)) + Vec2::new(2.0, 2.0).dist(m);
    assert_eq!(out.as_slice()[0].kind, TapKind::Diffracted);
    assert!(close(out.as_slice()[0].length_m, want, 1e-12));
}

#[test]
fn silent_outside_or_inside_blockers_and_for_nan() {
    let w = walled(ObstacleKind::High);
    let p = SoundPaths::new(&w, PathParams::default()).unwrap();
    let mut out = TapList::new();
    for m in [
        Vec2::new(5.0, 5.0),
        Vec2::new(11.0, 5.0),
        Vec2::new(f64::NAN, 1.0),
    ] {
        p.compute(m, &mut out);
        assert!(out.is_empty(), "{m:?}");
    }
}

#[test]
fn bad_parameters_are_rejected() {
    let w = walled(ObstacleKind::High);
    let bad = PathParams {
        diffraction_freq_hz: f64::NAN,
        ..PathParams::default()
    };
    let e = SoundPaths::new(&w, bad).unwrap_err();
    assert!(e.to_string().contains("diffraction_freq_hz"), "{e}");
}
