//! Fuzzes the CAN decoders of both sides and every profile.
//!
//! Input: byte 0 picks the configuration (profile, inversion, IR sensor
//! count); the rest is cut into 13-byte frames (`can_id` u32 LE, `len`, 8
//! data bytes). Every decoder must return without panicking, and every
//! `phonotaxis` frame that decodes must re-encode to the identical frame.
//! In the `cia402` profile every frame also goes to a booting node's
//! boot machine (SDO client) and to an emulated drive (SDO server, NMT,
//! PDOs), which must not panic either.
#![no_main]

use libfuzzer_sys::fuzz_target;
use phonotaxis::clock::Time;
use phonotaxis::protocol::can::cia402::nmt;
use phonotaxis::protocol::can::{
    CanConfig, CanProfile, DeviceCodec, Frame, LeftWheelCanConfig, ProfileKind,
    RightWheelCanConfig, errframe, odrive, phonotaxis as pt,
};
use phonotaxis::simnode::cia402::Cia402Drives;
use phonotaxis::simnode::emulator::DriveEmulator;

fn config(sel: u8) -> CanConfig {
    let mut c = CanConfig {
        profile: match (sel & 1, sel & 8) {
            (_, 8) => ProfileKind::Cia402,
            (0, _) => ProfileKind::Phonotaxis,
            _ => ProfileKind::Odrive,
        },
        ir_sensor_count: 1 + (sel >> 4),
        ..CanConfig::default()
    };
    c.left = LeftWheelCanConfig {
        node_id: 1,
        invert: sel & 2 != 0,
        gear_ratio: 1.0,
    };
    c.right = RightWheelCanConfig {
        node_id: 2,
        invert: sel & 4 != 0,
        gear_ratio: 12.5,
    };
    c
}

fn check_reencode(f: &Frame) {
    let Some(id) = f.std_id() else { return };
    let same = |g: Frame| assert_eq!(g, *f, "re-encode differs for {f}");
    if let Ok(m) = pt::decode_setpoint(f) {
        same(pt::encode_setpoint(id, &m).expect("decoded setpoint re-encodes"));
    }
    if let Ok(m) = pt::decode_encoder(f) {
        same(pt::encode_encoder(id, &m).expect("decoded encoder re-encodes"));
    }
    if let Ok(m) = pt::decode_status(f) {
        same(pt::encode_status(id, &m).expect("decoded status re-encodes"));
    }
    if let Ok(m) = pt::decode_ir(f) {
        same(pt::encode_ir(id, &m).expect("decoded ir re-encodes"));
    }
    let (node, _) = odrive::split_id(id);
    if let Ok(m) = odrive::decode_input_vel(f) {
        let g = odrive::encode_input_vel(node, &m).expect("decoded Set_Input_Vel re-encodes");
        assert_eq!((g.len, g.data), (f.len, f.data));
    }
}

fuzz_target!(|data: &[u8]| {
    let Some((&sel, rest)) = data.split_first() else {
        return;
    };
    let c = config(sel);
    let (Ok(host), Ok(dev)) = (CanProfile::from_config(&c), DeviceCodec::from_config(&c)) else {
        return;
    };
    let t = |k: usize| Time::from_nanos(k as u64 * 1_000_000);
    let mut boot = host.boot_nodes();
    if let Some(nodes) = &mut boot {
        for n in nodes.iter_mut() {
            n.start(t(0));
            // Straight to the SDO phase: the boot-up message.
            n.on_frame(&nmt::encode_heartbeat(n.node(), nmt::NmtState::BootUp), t(0));
        }
    }
    let mut drives = (c.profile == ProfileKind::Cia402).then(|| Cia402Drives::new(&c));
    for (k, chunk) in rest.chunks(13).enumerate() {
        let mut b = [0u8; 13];
        b[..chunk.len()].copy_from_slice(chunk);
        let mut d = [0u8; 8];
        d.copy_from_slice(&b[5..13]);
        let f = Frame {
            id: u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
            len: b[4],
            data: d,
        };
        let _ = host.decode_inbound(&f);
        let _ = dev.decode_command(&f);
        if let Some(nodes) = &mut boot {
            for n in nodes.iter_mut() {
                let _ = n.on_frame(&f, t(k));
                let _ = n.poll(t(k));
            }
        }
        if let Some(d) = &mut drives {
            d.on_frame(&f, t(k));
            d.tick(t(k));
            d.emit(&mut |_| {});
        }
        let _ = errframe::classify(&f);
        // Re-encoding applies to well-formed standard data frames.
        if !f.is_remote() && f.len <= 8 && f.data[usize::from(f.len)..].iter().all(|&x| x == 0) {
            check_reencode(&f);
        }
    }
});
