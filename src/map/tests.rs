use super::*;
use proptest::prelude::*;

fn params() -> MapParams {
    MapParams {
        cell_m: 0.04,
        hit_logodds: 0.85,
        free_logodds: 0.4,
        decay_time_s: 30.0,
        reach_m: 1.0,
        guard: Some((0.12, 0.2)),
        guard_min_bearing_rad: 30f64.to_radians(),
        min_range_m: 0.04,
        max_range_m: 0.8,
        navigate: None,
        footprint_m: 0.0,
    }
}

/// A sensor at the centre looking along `deg`.
fn sensor(deg: f64) -> SensorPose {
    SensorPose {
        x_m: 0.0,
        y_m: 0.0,
        beam_rad: deg.to_radians(),
    }
}

/// One tick of the map with a single fresh reading `r` of the sensor `s`.
fn sense(
    m: &mut ObstacleMap,
    p: &MapParams,
    o: &OdomPose,
    r: IrMeasurement,
    s: SensorPose,
    dt_s: f64,
) {
    m.update(p, o, &[r], &[0.0], &[s], dt_s);
}

fn at(m: &ObstacleMap, x: f64, y: f64) -> Cell {
    let g = m.grid();
    g.state(g.cell_of(x, y))
}

#[test]
fn a_hit_marks_its_cell_and_frees_the_beam_before_it() {
    let p = params();
    let mut m = ObstacleMap::new(p.cell_m);
    let o = OdomPose::default();
    sense(&mut m, &p, &o, IrMeasurement::at(0.5), sensor(0.0), 0.005);
    assert_eq!(at(&m, 0.5, 0.001), Cell::Occupied);
    for x in [0.05, 0.2, 0.4] {
        assert_eq!(at(&m, x, 0.001), Cell::Free, "{x}");
    }
    assert_eq!(at(&m, 0.6, 0.001), Cell::Unknown, "beyond the hit");
    assert_eq!(at(&m, 0.2, 0.3), Cell::Unknown, "off the beam");
}

#[test]
fn nothing_seen_frees_to_the_range_and_fold_back_frees_nothing() {
    let p = params();
    let mut m = ObstacleMap::new(p.cell_m);
    let o = OdomPose::default();
    sense(&mut m, &p, &o, IrMeasurement::clear(), sensor(90.0), 0.005);
    assert_eq!(at(&m, 0.001, 0.7), Cell::Free);
    assert_eq!(at(&m, 0.001, 0.9), Cell::Unknown);
    // Below the 4 cm minimum the sensor folds back: "something very close",
    // no free space claimed.
    let mut f = ObstacleMap::new(p.cell_m);
    sense(&mut f, &p, &o, IrMeasurement::at(0.01), sensor(0.0), 0.005);
    assert_eq!(at(&f, 0.041, 0.001), Cell::Occupied);
    assert_eq!(at(&f, 0.001, 0.001), Cell::Unknown);
}

#[test]
fn a_reading_is_integrated_once_and_dropouts_change_nothing() {
    let p = params();
    let mut m = ObstacleMap::new(p.cell_m);
    let o = OdomPose::default();
    let s = [sensor(0.0)];
    let c = m.grid().cell_of(0.5, 0.001);
    sense(&mut m, &p, &o, IrMeasurement::at(0.5), s[0], 0.005);
    let once = m.grid().logodds(c);
    // The same sample again (its age grew by dt): not a new measurement.
    m.update(&p, &o, &[IrMeasurement::at(0.5)], &[0.005], &s, 0.005);
    assert!((m.grid().logodds(c) - once).abs() < 1e-3);
    sense(&mut m, &p, &o, IrMeasurement::missing(), s[0], 0.005);
    assert!((m.grid().logodds(c) - once).abs() < 1e-3);
    // A new sample adds.
    sense(&mut m, &p, &o, IrMeasurement::at(0.5), s[0], 0.005);
    assert!(m.grid().logodds(c) > once + 0.5);
}

#[test]
fn the_map_follows_the_pose_into_the_odometry_frame() {
    let p = params();
    let mut m = ObstacleMap::new(p.cell_m);
    let pose = OdomPose {
        x_m: 1.0,
        y_m: 2.0,
        heading_rad: std::f64::consts::FRAC_PI_2,
    };
    sense(
        &mut m,
        &p,
        &pose,
        IrMeasurement::at(0.5),
        sensor(0.0),
        0.005,
    );
    assert_eq!(at(&m, 1.001, 2.5), Cell::Occupied);
}

/// A box face 0.55 m to the left, seen by beams at 50°–57°.
fn face_map(p: &MapParams) -> ObstacleMap {
    let mut m = ObstacleMap::new(p.cell_m);
    let o = OdomPose::default();
    for k in 0..8 {
        let deg = 50.0 + f64::from(k);
        let d = 0.55 / deg.to_radians().sin();
        sense(&mut m, p, &o, IrMeasurement::at(d), sensor(deg), 0.005);
    }
    m
}

#[test]
fn unknown_cells_beside_a_seen_face_are_guarded() {
    let p = params();
    let m = face_map(&p);
    let o = OdomPose::default();
    let keep = 0.37;
    // Points within the guard band (the face itself is farther).
    let near = |p: &MapParams| {
        let (mut all, mut band) = (0, 0);
        m.obstacles(p, &o, keep, |x, y| {
            all += 1;
            band += usize::from(x.hypot(y) < keep + 0.125);
            true
        });
        (all, band)
    };
    let off = MapParams { guard: None, ..p };
    let (all_off, band_off) = near(&off);
    assert!(all_off >= 4, "the face itself: {all_off}");
    assert_eq!(band_off, 0);
    let (_, band_on) = near(&p);
    assert!(band_on > 0, "the unknown corner beside the face");
    // Nothing seen: nothing guarded.
    let empty = ObstacleMap::new(p.cell_m);
    let mut n = 0;
    empty.obstacles(&p, &o, keep, |_, _| {
        n += 1;
        true
    });
    assert_eq!(n, 0);
}

#[test]
fn obstacles_come_nearest_first_and_stop_when_asked() {
    let p = MapParams {
        guard: None,
        ..params()
    };
    let mut m = ObstacleMap::new(p.cell_m);
    let o = OdomPose::default();
    for (deg, d) in [(0.0, 0.7), (90.0, 0.3), (180.0, 0.5)] {
        sense(&mut m, &p, &o, IrMeasurement::at(d), sensor(deg), 0.005);
    }
    let mut seen = Vec::new();
    m.obstacles(&p, &o, 0.37, |x, y| {
        seen.push(x.hypot(y));
        true
    });
    assert_eq!(seen.len(), 3, "{seen:?}");
    assert!(seen.windows(2).all(|w| w[0] <= w[1] + 0.06), "{seen:?}");
    // Each point is where its beam hit (the cell's hit box), to the box's
    // step and never farther: not the cell's corner 2.8 cm nearer.
    let step = p.cell_m / grid::BOX_STEPS * std::f64::consts::SQRT_2;
    for (got, hit) in seen.iter().zip([0.3, 0.5, 0.7]) {
        assert!(*got <= hit + 1e-9 && *got > hit - step, "{seen:?}");
    }
    let mut first = 0;
    m.obstacles(&p, &o, 0.37, |_, _| {
        first += 1;
        false
    });
    assert_eq!(first, 1);
}

/// The points of both scans, up to `limit` of them.
/// The points of each walk, stopped after `limit`: memo, bits, cells.
fn scans(m: &ObstacleMap, p: &MapParams, o: &OdomPose, limit: usize) -> [Vec<(f64, f64)>; 3] {
    [
        Walk::Bits { memo: true },
        Walk::Bits { memo: false },
        Walk::Cells,
    ]
    .map(|walk| {
        let mut v = Vec::new();
        m.scan(p, (o, o.heading_rad.sin_cos()), 0.37, walk, |x, y| {
            v.push((x, y));
            v.len() < limit
        });
        v
    })
}

#[test]
fn a_walk_beyond_the_memo_gives_the_full_scan_too() {
    // Every cell of the 63 × 63 square of the 1.2 m reach occupied: more
    // than the memo holds, so the query walks the bits, each time.
    let p = MapParams {
        guard: None,
        reach_m: 1.2,
        ..params()
    };
    let mut m = ObstacleMap::new(p.cell_m);
    for x in -31..=31 {
        for y in -31..=31 {
            m.grid.add((x, y), 1.0);
        }
    }
    let o = OdomPose::default();
    for _ in 0..2 {
        let [memo, fast, full] = scans(&m, &p, &o, usize::MAX);
        assert!(full.len() > ring_cache::CAPACITY, "{}", full.len());
        assert_eq!(fast, full);
        assert_eq!(memo, full);
    }
}

/// What the memo test does to a map between queries.
#[derive(Debug, Clone)]
enum Op {
    Add((i64, i64), f32),
    /// A hit at a fraction of the cell (widens its box, maybe within an
    /// epoch: the memo must read the box as it is now).
    Hit((i64, i64), f32, (f64, f64)),
    Decay(f64),
    Follow(f64, f64),
    Clear,
    Query((f64, f64, f64), usize),
}

fn op() -> impl Strategy<Value = Op> {
    let c = (-40i64..40, -40i64..40);
    let pose = (-1.2f64..1.2, -1.2f64..1.2, -3.2f64..3.2);
    prop_oneof![
        6 => (c.clone(), -1.5f32..1.5).prop_map(|(c, d)| Op::Add(c, d)),
        // Hits in the few cells round the two fixed query poses, so a cell
        // is hit again after a query.
        4 => ((3i64..11, -9i64..-1), 0.0f32..1.5, (0.0f64..1.0, 0.0f64..1.0))
            .prop_map(|(c, d, at)| Op::Hit(c, d, at)),
        2 => (0.0f64..0.02).prop_map(Op::Decay),
        1 => (-4.0f64..4.0, -4.0f64..4.0).prop_map(|(x, y)| Op::Follow(x, y)),
        1 => Just(Op::Clear),
        // Few poses, so queries repeat a cell and the memo is hit.
        6 => (prop_oneof![Just((0.3, -0.2, 0.5)), Just((0.31, -0.19, 2.0)), pose], 1usize..200)
            .prop_map(|(p, l)| Op::Query(p, l)),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// The bit-driven ring scan, memoised or not, yields the full scan's
    /// points, bit for bit and in the same order, also when stopped early.
    #[test]
    fn the_bit_scan_is_the_full_scan(
        cells in proptest::collection::vec((-70i64..70, -70i64..70), 0..400),
        pose in (-1.5f64..1.5, -1.5f64..1.5, -3.2f64..3.2),
        shift in (-3.0f64..3.0, -3.0f64..3.0),
        limit in 1usize..400,
        // 2.6 m: a square wider than rings::MAX_SIDE (the ring-by-ring reads).
        reach_m in prop_oneof![Just(1.0), Just(1.2), Just(2.6)],
    ) {
        let p = MapParams { guard: None, reach_m, ..params() };
        let mut m = ObstacleMap::new(p.cell_m);
        // Scroll first, so the window's storage wraps round.
        m.grid.follow(shift.0, shift.1);
        let c0 = m.grid.cell_of(shift.0, shift.1);
        for (x, y) in cells {
            m.grid.add((c0.0 + x, c0.1 + y), 1.0);
        }
        let o = OdomPose { x_m: shift.0 + pose.0, y_m: shift.1 + pose.1, heading_rad: pose.2 };
        let [memo, fast, full] = scans(&m, &p, &o, limit);
        prop_assert_eq!(&fast, &full);
        prop_assert_eq!(memo, full);
    }

    /// The memo is never stale: across every change of the grid (hits,
    /// passes, decay, scrolling, clearing) each query through it gives the
    /// full scan's points; the reach changes too (its rings are in the key),
    /// and a hit that only widens an occupied cell's box (no new epoch)
    /// moves the cell's point in the memo's answer too.
    #[test]
    fn the_memo_follows_every_change_of_the_map(
        ops in proptest::collection::vec(op(), 1..150),
        reach_m in prop_oneof![Just(0.6), Just(1.0)],
    ) {
        let mut m = ObstacleMap::new(0.04);
        for op in ops {
            match op {
                Op::Add(c, d) => m.grid.add(c, d),
                Op::Hit(c, d, (fx, fy)) => {
                    let at = ((c.0 as f64 + fx) * 0.04, (c.1 as f64 + fy) * 0.04);
                    m.grid.add_hit(c, d, Some(at));
                }
                // Every row once, so an occupied cell may decay away.
                Op::Decay(dt) => (0..grid::GRID_CELLS).for_each(|_| m.grid.decay_step(dt, 3.0)),
                Op::Follow(x, y) => m.grid.follow(x, y),
                Op::Clear => m.clear(0.04),
                Op::Query((x_m, y_m, heading_rad), limit) => {
                    let reach = if limit % 2 == 0 { reach_m } else { 1.2 };
                    let p = MapParams { guard: None, reach_m: reach, ..params() };
                    let o = OdomPose { x_m, y_m, heading_rad };
                    let [memo, _, full] = scans(&m, &p, &o, limit);
                    prop_assert_eq!(memo, full);
                }
            }
        }
    }
}

#[test]
fn the_body_footprint_is_marked_free_but_an_occupied_cell_is_kept() {
    let p = MapParams {
        footprint_m: 0.29,
        ..params()
    };
    let mut m = ObstacleMap::new(p.cell_m);
    let o = OdomPose::default();
    // A cell seen occupied before the footprint covers it (a point robot's
    // map, then the body's).
    sense(
        &mut m,
        &params(),
        &o,
        IrMeasurement::at(0.2),
        sensor(0.0),
        0.005,
    );
    assert_eq!(at(&m, 0.2, 0.001), Cell::Occupied);
    // A second later (the footprint is refreshed at least once a second).
    sense(&mut m, &p, &o, IrMeasurement::missing(), sensor(0.0), 1.5);
    assert_eq!(at(&m, 0.2, 0.001), Cell::Occupied, "kept");
    for (x, y) in [(-0.2, 0.0), (0.0, 0.2), (0.15, -0.15)] {
        assert_eq!(at(&m, x, y), Cell::Free, "({x}, {y}) inside the body");
    }
    assert_eq!(at(&m, -0.36, 0.0), Cell::Unknown, "outside the body");
    // Driving on marks the new footprint; the old one stays free behind.
    let on = OdomPose { x_m: 0.3, ..o };
    sense(
        &mut m,
        &p,
        &on,
        IrMeasurement::missing(),
        sensor(0.0),
        0.005,
    );
    assert_eq!(at(&m, 0.5, 0.0), Cell::Free);
    assert_eq!(at(&m, -0.2, 0.0), Cell::Free);
}

#[test]
fn unknown_behind_gives_only_unknown_cells_behind_the_axle_within_reach() {
    let p = MapParams {
        footprint_m: 0.29,
        ..params()
    };
    let mut m = ObstacleMap::new(p.cell_m);
    let o = OdomPose {
        x_m: 0.0,
        y_m: 0.0,
        heading_rad: 0.5,
    };
    sense(&mut m, &p, &o, IrMeasurement::missing(), sensor(0.0), 0.005);
    let mut pts = Vec::new();
    m.unknown_behind(&o, o.heading_rad.sin_cos(), 0.45, |x, y| {
        pts.push((x, y));
        true
    });
    assert!(!pts.is_empty());
    let mut last = 0.0;
    for &(x, y) in &pts {
        let d = x.hypot(y);
        assert!(x < 0.0, "({x}, {y}) is not behind");
        // Outside the free footprint, inside the reach; nearest rings
        // first (within a ring's spread).
        assert!((0.26..=0.45).contains(&d), "({x}, {y}) at {d}");
        assert!(d + 0.08 >= last, "out of order: {d} after {last}");
        last = d;
    }
    let on_line = |m: &ObstacleMap| {
        let mut n = 0;
        m.unknown_behind(&o, o.heading_rad.sin_cos(), 0.45, |x, y| {
            n += usize::from(y.abs() < 0.01 && x < 0.0);
            true
        });
        n
    };
    assert!(on_line(&m) > 0);
    // Seen free (a beam looking backwards): nothing is returned there.
    let back = SensorPose {
        beam_rad: std::f64::consts::PI,
        ..sensor(0.0)
    };
    sense(&mut m, &p, &o, IrMeasurement::clear(), back, 0.005);
    assert_eq!(
        on_line(&m),
        0,
        "the free beam behind still counts as unknown"
    );
    // Stops when asked.
    let mut k = 0;
    m.unknown_behind(&o, o.heading_rad.sin_cos(), 0.45, |_, _| {
        k += 1;
        k < 3
    });
    assert_eq!(k, 3);
}
