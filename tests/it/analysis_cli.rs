//! `phonotaxis analyze`: the JSON report's fields and the plots.

use crate::runner_support;

fn phonotaxis(args: &[&str]) -> std::process::Output {
    runner_support::phonotaxis()
        .args(args)
        .output()
        .expect("the binary runs")
}

#[test]
fn poles_json_has_the_summary_fields() {
    let out = phonotaxis(&["analyze", "poles", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["points"], 1600);
    assert_eq!(v["unstable_points"], 0);
    assert!(v["max_controlled_real_part"].as_f64().unwrap() < 0.0);
    assert_eq!(v["uncontrolled_modes"], 1600);
    assert_eq!(v["per_point"].as_array().unwrap().len(), 1600);
    assert_eq!(v["model"], "eq28");
}

#[test]
fn poles_plot_writes_png_and_svg() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("poles.png");
    let svg = dir.path().join("poles.svg");
    for f in [&png, &svg] {
        let out = phonotaxis(&["analyze", "poles", "--plot", f.to_str().unwrap()]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("<svg") && text.contains("Near the imaginary axis"));
}

#[test]
fn bad_plot_extension_and_bad_config_fail_cleanly() {
    let out = phonotaxis(&["analyze", "poles", "--plot", "/tmp/x.gif"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains(".png or .svg"));
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("bad.toml");
    std::fs::write(&cfg, "[controller]\nk_v = -1.0\n").unwrap();
    let out = phonotaxis(&["analyze", "poles", "--config", cfg.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(78), "EX_CONFIG");
    assert!(String::from_utf8_lossy(&out.stderr).contains("controller.k_v"));
}

#[test]
fn clearance_json_reports_the_claims() {
    let out = phonotaxis(&["analyze", "clearance", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["rows"].as_array().unwrap().len(), 7);
    assert_eq!(v["claims"]["y_s_grows_with_beta_nonlinear"], true);
}

#[test]
fn text_reports_are_printed() {
    for (args, needle) in [
        (&["analyze", "poles"][..], "unstable points"),
        (&["analyze", "clearance"][..], "y_s grows with beta"),
    ] {
        let out = phonotaxis(args);
        assert!(out.status.success());
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains(needle), "{args:?}: {text}");
    }
}
