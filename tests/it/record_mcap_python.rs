//! An independent reader, Python's `mcap` (pinned in
//! scripts/setup's venv), reads a `run --sim --record` file: schemas,
//! channels, message counts per channel (equal to ours), statistics and
//! timestamps (tests/record_mcap.py).
//!
//! Needs the venv that `scripts/setup` creates under `.cache/venv`. Without
//! it this test FAILS (it does not skip): run `scripts/setup`.

#![allow(clippy::unwrap_used)]

use crate::record_support;
use crate::venv;

use phonotaxis::record::channels::CHANNELS;
use phonotaxis::record::mcap_read::McapFile;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

#[test]
fn python_mcap_reads_the_recording() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let py = venv::python("the MCAP cross-check needs Python mcap");
    let dir = tempfile::tempdir().unwrap();
    let (path, err) = record_support::record_sim_run(dir.path(), 2.5, &[]);
    let out = Command::new(&py)
        .arg(root.join("tests/record_mcap.py"))
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "python: {}\ndaemon: {err}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["problems"], Value::Array(vec![]), "{v}");
    assert!(v["library"].as_str().unwrap().starts_with("phonotaxis "));

    // Every channel, with its schema and encoding.
    let channels = v["channels"].as_object().unwrap();
    assert_eq!(channels.len(), CHANNELS.len());
    for (topic, schema, encoding) in CHANNELS {
        let c = &channels[*topic];
        assert_eq!(c["schema"], *schema, "{topic}");
        assert_eq!(c["encoding"], *encoding, "{topic}");
    }
    let schemas: Vec<&str> = v["schemas"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap())
        .collect();
    assert!(schemas.contains(&"foxglove.FrameTransform"));
    assert!(schemas.contains(&"foxglove.SceneUpdate"));

    // The same message counts as our reader, and plausible rates for a
    // 2.5 s run: 200 Hz ticks, 48 kHz / 512-frame audio periods.
    let ours = McapFile::open(&path).unwrap();
    let mut mine: BTreeMap<String, u64> = BTreeMap::new();
    for m in &ours.messages {
        *mine.entry(ours.topics[&m.channel].clone()).or_default() += 1;
    }
    let theirs: BTreeMap<String, u64> = v["counts"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(k, n)| (k.clone(), n.as_u64().unwrap()))
        .collect();
    assert_eq!(mine, theirs);
    let n = |t: &str| theirs.get(t).copied().unwrap_or(0);
    assert!(n("/replay/tick") > 300, "{theirs:?}");
    assert_eq!(n("/control"), n("/replay/tick"));
    assert!(n("/audio") > 150, "{theirs:?}");
    assert!(n("/can/rx") > n("/replay/tick"), "{theirs:?}");
    assert!(n("/can/tx") >= n("/replay/tick"), "{theirs:?}");
    assert!(
        n("/tf") > 30 && n("/scene") > 30 && n("/ir") > 30,
        "{theirs:?}"
    );
    assert!(n("/localizer/estimate") > 50, "{theirs:?}");
    assert_eq!(n("/config"), 1);
}
