//! `phonotaxis analyze poles|clearance`: the stability (eq. 28, Fig. 7) and
//! positional (eqs. 29–31) analysis of the configured controller.

use crate::analysis::{self, ClearanceSpec, SweepModel, SweepReport, SweepSpec};
use crate::config::Config;
use crate::plot::{self, Legend, Panel, Series, Style};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Arguments of `analyze`.
#[derive(Debug, clap::Args)]
pub(super) struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(Debug, clap::Subcommand)]
enum What {
    /// Eigenvalues of eq. 28's A over the Fig. 7 sweep (1600 points).
    Poles(PolesArgs),
    /// y_s at x_s = 0 (eqs. 29–31) against the β_i scale.
    Clearance(ClearanceArgs),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum ModelArg {
    /// The paper's eq. 28 (row 5's sign derived).
    Eq28,
    /// The exact Jacobian of the implemented closed loop.
    Exact,
}

/// Arguments of `analyze poles`.
#[derive(Debug, clap::Args)]
pub(super) struct PolesArgs {
    /// Configuration file (default: the built-in defaults, Table I).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Print the report as JSON (with every point) instead of a summary.
    #[arg(long)]
    json: bool,
    /// Draw the poles like Fig. 7 into FILE.svg or FILE.png.
    #[arg(long, value_name = "FILE")]
    plot: Option<PathBuf>,
    /// Which linearization.
    #[arg(long, value_enum, default_value = "eq28")]
    model: ModelArg,
}

/// Arguments of `analyze clearance`.
#[derive(Debug, clap::Args)]
pub(super) struct ClearanceArgs {
    /// Configuration file (default: the built-in defaults, Table I).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
    /// φ_d, deg.
    #[arg(long, default_value_t = 225.0)]
    phi_d_deg: f64,
    /// v_d, m/s.
    #[arg(long, default_value_t = 0.1)]
    v_d: f64,
    /// r_c: range error at the desired state, m.
    #[arg(long, default_value_t = 0.2)]
    r_c: f64,
    /// C: bearing of the sound relative to φ_d, rad.
    #[arg(long, default_value_t = 0.0)]
    c_rad: f64,
    /// d₀: distance at which e^{−n d} is linearized (eq. 15), m.
    #[arg(long, default_value_t = 0.3)]
    d0: f64,
    /// Scales of the β_i to evaluate, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "0.25,0.5,1,2,4,8,16")]
    beta_scales: Vec<f64>,
}

fn load(path: Option<&Path>) -> anyhow::Result<Config> {
    Ok(match path {
        Some(p) => Config::from_file(p)?,
        None => Config::default(),
    })
}

/// Runs `analyze`.
pub(super) fn run(args: &Args) -> anyhow::Result<ExitCode> {
    match &args.what {
        What::Poles(a) => poles(a),
        What::Clearance(a) => clearance(a),
    }
}

fn poles(a: &PolesArgs) -> anyhow::Result<ExitCode> {
    let cfg = load(a.config.as_deref())?;
    let model = match a.model {
        ModelArg::Eq28 => SweepModel::Eq28,
        ModelArg::Exact => SweepModel::Exact,
    };
    let report = analysis::sweep(&cfg.robot, &cfg.controller, &SweepSpec::fig7(), model)?;
    if let Some(path) = &a.plot {
        plot_poles(path, &report)?;
    }
    if a.json {
        super::emit(&(serde_json::to_string_pretty(&report)? + "\n"))?;
    } else {
        super::emit(&summary(&report))?;
    }
    Ok(ExitCode::SUCCESS)
}

fn summary(r: &SweepReport) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "model: {:?}, wall-side sensor angles xi = {:?} deg",
        r.model, r.xi_deg
    );
    let _ = writeln!(o, "points: {}", r.points);
    let _ = writeln!(
        o,
        "unstable points (a controlled mode with Re >= 0): {}",
        r.unstable_points
    );
    let _ = writeln!(
        o,
        "max real part of a controlled mode: {:.6e}",
        r.max_controlled_real_part
    );
    let _ = writeln!(
        o,
        "uncontrolled (fixed) modes: {} in all, {}..{} per point, max |Re| {:.1e}",
        r.uncontrolled_modes,
        r.uncontrolled_per_point[0],
        r.uncontrolled_per_point[1],
        r.max_uncontrolled_abs_real_part
    );
    if let Some(s) = &r.slowest_controlled {
        let p = &r.per_point[s.index];
        let _ = writeln!(
            o,
            "slowest controlled mode {:.3e}{:+.3e}i at phi_d = {} deg, v_d = {}, p = {}, k_v = {}, k_phi = {}",
            s.pole[0], s.pole[1], p.phi_d_deg, p.v_d_mps, p.p, p.k_v, p.k_phi
        );
    }
    o
}

fn plot_poles(path: &Path, r: &SweepReport) -> anyhow::Result<()> {
    let mut controlled = Vec::new();
    let mut fixed = Vec::new();
    for p in &r.per_point {
        controlled.extend(p.controlled.iter().map(|c| (c[0], c[1])));
        fixed.extend(p.uncontrolled.iter().map(|c| (c[0], c[1])));
    }
    let near: Vec<_> = controlled
        .iter()
        .copied()
        .filter(|(re, im)| *re > -0.02 && im.abs() < 0.05)
        .collect();
    let axis = [(0.0, -1e3), (0.0, 1e3)];
    let axis_series = Series::new("", &axis, Style::Line(1), 7);
    let series = |c: &'static str, pts| Series::new(c, pts, Style::Dots(2), 0);
    let fixed_series = Series::new("uncontrolled (fixed) modes", &fixed, Style::Crosses(5), 1);
    let title = match r.model {
        SweepModel::Eq28 => "Poles of eq. 28 over the Fig. 7 sweep",
        SweepModel::Exact => "Poles of the exact closed-loop Jacobian",
    };
    let panels = [
        Panel {
            title,
            x_label: "Re",
            y_label: "Im",
            series: vec![
                series("controlled modes", &controlled),
                fixed_series.clone(),
            ],
            ..Panel::default()
        },
        Panel {
            title: "Near the imaginary axis",
            x_label: "Re",
            y_label: "Im",
            x_range: Some((-0.02, 0.002)),
            y_range: Some((-0.05, 0.05)),
            series: vec![axis_series, series("controlled modes", &near), fixed_series],
            legend: Legend::UpperLeft,
            ..Panel::default()
        },
    ];
    plot::render(path, &panels, 2, (1400, 600))?;
    Ok(())
}

fn clearance(a: &ClearanceArgs) -> anyhow::Result<ExitCode> {
    let cfg = load(a.config.as_deref())?;
    let spec = ClearanceSpec {
        phi_d_deg: a.phi_d_deg,
        v_d_mps: a.v_d,
        r_c_m: a.r_c,
        bearing_offset_rad: a.c_rad,
        d0_m: a.d0,
        beta_scales: a.beta_scales.clone(),
    };
    let r = analysis::clearance(&cfg.robot, &cfg.controller, &spec)?;
    if a.json {
        super::emit(&(serde_json::to_string_pretty(&r)? + "\n"))?;
        return Ok(ExitCode::SUCCESS);
    }
    let mut o = String::new();
    let _ = writeln!(
        o,
        "phi_d = {} deg, v_d = {} m/s, r_c = {} m, C = {} rad, d0 = {} m (p = {:.4}, q = {:.4}), L = {} m",
        spec.phi_d_deg,
        spec.v_d_mps,
        spec.r_c_m,
        spec.bearing_offset_rad,
        spec.d0_m,
        r.p,
        r.q,
        r.half_track_m
    );
    let _ = writeln!(
        o,
        "{:>7} {:>12} {:>12} {:>12} {:>12} {:>12} {:>14}",
        "beta x", "y_s eq29", "dy/dk eq30", "dy/dk num", "phi_s eq31", "d nearest", "y_s nonlinear"
    );
    for row in &r.rows {
        let nl = row
            .y_s_nonlinear_m
            .map_or_else(|| "none".to_owned(), |y| format!("{y:.4}"));
        let _ = writeln!(
            o,
            "{:>7} {:>12.4} {:>12.4} {:>12.4} {:>12.4} {:>12.4} {:>14}",
            row.beta_scale,
            row.y_s_linear_m,
            row.dys_dk_eq30,
            row.dys_dk_numeric,
            row.phi_s_linear_rad,
            row.nearest_reading_linear_m,
            nl
        );
    }
    let c = &r.claims;
    let _ = writeln!(
        o,
        "y_s > 0 at Table I (eq. 29): {}",
        c.y_s_positive_at_table_one
    );
    let _ = writeln!(
        o,
        "y_s grows with beta: eq. 30 {}, nonlinear {}",
        c.y_s_grows_with_beta_linear, c.y_s_grows_with_beta_nonlinear
    );
    let _ = writeln!(
        o,
        "smallest beta scale with y_s > L: eq. 29 {:?}, nonlinear {:?}",
        c.min_scale_clear_linear, c.min_scale_clear_nonlinear
    );
    let _ = writeln!(
        o,
        "smallest beta scale with y_s > body radius {} m (no contact), nonlinear: {:?}",
        r.body_radius_m, c.min_scale_no_contact_nonlinear
    );
    let _ = writeln!(
        o,
        "phi_s < C at Table I (eq. 31): {}",
        c.phi_s_below_c_at_table_one
    );
    super::emit(&o)?;
    Ok(ExitCode::SUCCESS)
}
