//! The integration tests: one test crate, one module per area, so the
//! library is linked once for all of them (the HIL tests, tests/hil_*.rs,
//! and the package and arm64 parity tests, tests/packaging_deb*.rs and
//! tests/arm64_parity.rs, stay crates of their own: scripts select them by
//! name). Select a module with `cargo test --test it -- MODULE::`.
//!
//! The shared helpers live beside the other test crates (tests/*_support/,
//! tests/venv/, tests/canopen/), which include them too.

use phonotaxis::rt::alloc_count::CountingAlloc;

// One counting allocator serves every no-allocation test: its counts are per
// thread, so tests running in parallel do not disturb each other's.
#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

#[path = "../canopen/mod.rs"]
mod canopen;
#[path = "../daemon_support/mod.rs"]
mod daemon_support;
#[path = "../localize_support/mod.rs"]
mod localize_support;
#[path = "../loop_support/mod.rs"]
mod loop_support;
#[path = "../record_support/mod.rs"]
mod record_support;
#[path = "../runner_support/mod.rs"]
mod runner_support;
#[path = "../venv/mod.rs"]
mod venv;

mod acoustics_pra_peer;
mod alloc_count;
mod analysis_clearance;
mod analysis_cli;
mod analysis_jacobian;
mod analysis_poles;
mod check_config_cli;
mod controller_alloc;
mod controller_behaviour;
mod controller_closed_loop;
mod controller_proptest;
mod daemon_control_loop;
mod daemon_hostile;
mod daemon_record;
mod daemon_socket;
mod house_rules;
mod localize_alloc;
mod localize_cli;
mod localize_gate;
mod localize_grid;
mod localize_level;
mod localize_props;
mod localize_room;
mod localize_sign;
mod localize_stream;
mod map_alloc;
mod map_flank;
mod packaging_files;
mod packaging_unit;
mod protocol_alloc;
mod protocol_can;
mod protocol_can_link;
mod protocol_can_props;
mod protocol_cia402_loop;
mod protocol_cia402_peer;
mod protocol_ctl;
mod protocol_dbc;
mod protocol_odrive_loop;
mod record_codec_alloc;
mod record_failures;
mod record_live;
mod record_mcap_python;
mod record_replay;
mod sim_contact;
mod sim_lockstep;
mod sim_lockstep_alloc;
mod sim_run_exit;
mod sim_world;
