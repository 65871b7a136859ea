//! Draws the reconstructed Table II room (docs/table2-room.png):
//! `cargo run --example table2_room -- docs/table2-room.png`.
//!
//! Walls, the box (low or high: same footprint), the speaker, the start
//! positions p1–p3 with the robot's body (`[robot] body_radius_m` of the
//! built-in configuration, 0.32 m) and the three start headings
//! (σ = 0, 45, 90°), the straight line to the speaker and, for the high box,
//! the shortest way the sound bends round it.

use phonotaxis::sim::table2::{POSITIONS_M, SIGMAS_DEG, heading_for_sigma_rad, table2_cases};
use phonotaxis::sim::{SoundPaths, Vec2};
use plotters::prelude::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // The collision circle the simulator uses: the configured body radius.
    let body_m = phonotaxis::config::Config::default().robot.body_radius_m;
    let out = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "docs/table2-room.png".to_owned());
    let font = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";
    let labels = match std::fs::read(font) {
        Ok(bytes) => {
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok()
        }
        Err(_) => false,
    };
    let cases = table2_cases();
    let high = &cases[18].scenario;
    let world = high.world()?;
    let paths = SoundPaths::new(&world, high.path_params())?;

    let root = BitMapBackend::new(&out, (900, 900)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .margin(20)
        .x_label_area_size(if labels { 40 } else { 0 })
        .y_label_area_size(if labels { 50 } else { 0 })
        .build_cartesian_2d(-0.8f64..2.8f64, -0.8f64..2.8f64)?;
    if labels {
        chart
            .configure_mesh()
            .x_desc("x [m]")
            .y_desc("y [m]")
            .light_line_style(WHITE.mix(0.0))
            .draw()?;
    }
    let xy = |v: Vec2| (v.x, v.y);
    let closed = |vs: &[Vec2]| {
        let mut p: Vec<(f64, f64)> = vs.iter().map(|&v| xy(v)).collect();
        p.push(p[0]);
        p
    };
    chart.draw_series(std::iter::once(PathElement::new(
        closed(world.room().vertices()),
        BLACK.stroke_width(4),
    )))?;
    let obstacle = &world.user_obstacles()[0].polygon;
    chart.draw_series(std::iter::once(Polygon::new(
        obstacle
            .vertices()
            .iter()
            .map(|&v| xy(v))
            .collect::<Vec<_>>(),
        RGBColor(150, 150, 150).filled(),
    )))?;
    // Straight lines to the speaker, and the sound's way round the high box.
    let spk = world.speaker().position;
    for (i, p) in POSITIONS_M.iter().enumerate() {
        let p = Vec2::from_array(*p);
        chart.draw_series(DashedLineSeries::new(
            [xy(p), xy(spk)],
            6,
            4,
            RGBColor(120, 120, 120).stroke_width(1),
        ))?;
        let route = paths.route(p);
        chart.draw_series(std::iter::once(PathElement::new(
            route.iter().map(|&v| xy(v)).collect::<Vec<_>>(),
            RGBColor(220, 120, 0).stroke_width(2),
        )))?;
        // Body circle and the three start headings.
        let circle: Vec<(f64, f64)> = (0..=48)
            .map(|k| xy(p + Vec2::from_angle(f64::from(k) / 48.0 * std::f64::consts::TAU) * body_m))
            .collect();
        chart.draw_series(std::iter::once(PathElement::new(
            circle,
            BLUE.stroke_width(1),
        )))?;
        for (j, &sigma) in SIGMAS_DEG.iter().enumerate() {
            let h = heading_for_sigma_rad(sigma);
            let tip = p + Vec2::from_angle(h) * 0.28;
            let shade = [BLUE, RGBColor(0, 140, 0), RED][j];
            chart.draw_series(std::iter::once(PathElement::new(
                vec![xy(p), xy(tip)],
                shade.stroke_width(3),
            )))?;
        }
        chart.draw_series(std::iter::once(Circle::new(xy(p), 4, BLUE.filled())))?;
        if labels {
            chart.draw_series(std::iter::once(Text::new(
                format!("p{}", i + 1),
                (p.x + 0.08, p.y + 0.08),
                ("sans-serif", 22).into_font(),
            )))?;
        }
    }
    for &n in paths.nodes() {
        chart.draw_series(std::iter::once(Circle::new(xy(n), 4, BLACK.filled())))?;
    }
    chart.draw_series(std::iter::once(Circle::new(xy(spk), 9, RED.filled())))?;
    if labels {
        let f = ("sans-serif", 20).into_font();
        chart.draw_series([
            Text::new("speaker (0, 0)".to_owned(), (0.08, -0.2), f.clone()),
            Text::new("box: low or high".to_owned(), (1.45, 0.12), f.clone()),
            Text::new(
                "headings: blue σ=0, green σ=45°, red σ=90°".to_owned(),
                (-0.65, 2.55),
                f.clone(),
            ),
            Text::new(
                "orange: sound's shortest way round the high box".to_owned(),
                (-0.65, 2.42),
                f,
            ),
        ])?;
    }
    root.present()?;
    println!("wrote {out}");
    Ok(())
}
