//! The shipped udev rules and CAN bring-up example, checked on the host: the
//! rules as shipped cannot match a device (each carries a placeholder), and
//! the examples set what the daemon expects (bitrate, bus-off restart, the
//! configuration's defaults). `tests/hil_systemd_package.rs`
//! shows in the VM that udev reads the rules and that their forms work.

use std::path::PathBuf;

fn read(rel: &str) -> String {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("read {}: {e}", p.display()))
}

fn active_rules(text: &str) -> Vec<&str> {
    text.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .collect()
}

#[test]
fn every_shipped_udev_rule_carries_a_placeholder() {
    let text = read("udev/70-phonotaxis.rules");
    let rules = active_rules(&text);
    assert_eq!(rules.len(), 3, "gs_usb, PEAK and the sound card: {rules:?}");
    for r in &rules {
        assert!(
            r.contains("==\"YOUR_"),
            "a rule without a placeholder would match: {r}"
        );
        assert!(r.contains("ACTION==\"add\""), "{r}");
    }
    // The names docs/install.md and the config examples use.
    let can: Vec<&&str> = rules
        .iter()
        .filter(|r| r.contains("SUBSYSTEM==\"net\""))
        .collect();
    assert_eq!(can.len(), 2);
    assert!(
        can.iter()
            .all(|r| r.contains("NAME=\"robotcan\"") && r.contains("ATTR{tx_queue_len}=\"1000\""))
    );
    assert!(
        can[0].contains("ATTRS{idVendor}==\"1d50\", ATTRS{idProduct}==\"606f\", ATTRS{serial}==")
    );
    assert!(can[1].contains("DRIVERS==\"peak_usb\""));
    let sound: Vec<&&str> = rules
        .iter()
        .filter(|r| r.contains("SUBSYSTEM==\"sound\""))
        .collect();
    assert_eq!(sound.len(), 1);
    assert!(sound[0].contains("KERNEL==\"card*\"") && sound[0].contains("ATTR{id}=\"robotmic\""));
    // Every placeholder is documented.
    let doc = read("docs/install.md");
    for word in text.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_')) {
        if word.starts_with("YOUR_") {
            assert!(
                doc.contains(word),
                "docs/install.md does not explain {word}"
            );
        }
    }
}

#[test]
fn the_networkd_example_sets_bitrate_and_bus_off_restart() {
    let text = read("systemd/network/80-phonotaxis-can.network");
    let lines = active_rules(&text);
    for want in [
        "[Match]",
        "Name=robotcan",
        "[CAN]",
        "BitRate=500K",
        "RestartSec=100ms",
    ] {
        assert!(lines.contains(&want), "{want} missing: {lines:?}");
    }
    // The same bitrate as the default configuration documents.
    let bps = phonotaxis::config::Config::default().can.bitrate_bps;
    assert_eq!(bps, 500_000);
}

#[test]
fn the_can_template_unit_defaults_match_the_configuration() {
    let text = read("systemd/phonotaxis-can@.service");
    assert!(text.contains("Environment=BITRATE=500000 RESTART_MS=100 TXQUEUELEN=1000"));
    assert!(text.contains("type can bitrate ${BITRATE} restart-ms ${RESTART_MS}"));
    assert!(text.contains("BindsTo=sys-subsystem-net-devices-%i.device"));
}
