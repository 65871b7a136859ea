//! Unit tests of the SDO client, against hand-written CiA 301 frames and
//! against the server of `sdo_server.rs`.

use super::*;
use crate::protocol::can::cia402::sdo_server::{ObjectDictionary, SdoServer};

fn ms(n: u64) -> Time {
    Time::from_nanos(n * 1_000_000)
}

fn frame(id: u16, d: [u8; 8]) -> Frame {
    Frame::standard(id, &d).unwrap()
}

/// A dictionary of byte strings; unknown objects abort 0x06020000.
#[derive(Default)]
struct Dict(Vec<(u16, u8, Vec<u8>)>);

impl ObjectDictionary for Dict {
    fn read(&self, index: u16, sub: u8, out: &mut [u8; SDO_MAX_LEN]) -> Result<usize, u32> {
        let (_, _, v) = self
            .0
            .iter()
            .find(|e| (e.0, e.1) == (index, sub))
            .ok_or(abort::NO_OBJECT)?;
        out[..v.len()].copy_from_slice(v);
        Ok(v.len())
    }
    fn write(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), u32> {
        let e = self
            .0
            .iter_mut()
            .find(|e| (e.0, e.1) == (index, sub))
            .ok_or(abort::NO_OBJECT)?;
        e.2 = data.to_vec();
        Ok(())
    }
}

/// Runs one transfer between client and server to its end.
fn run(c: &mut SdoClient, s: &mut SdoServer, od: &mut Dict, first: Frame) -> (SdoStep, usize) {
    let mut req = first;
    let mut frames = 1;
    loop {
        let ans = s.on_request(&req, od).expect("server answers");
        match c.on_frame(&ans, ms(1)) {
            SdoStep::Send(f) => {
                req = f;
                frames += 1;
            }
            other => return (other, frames),
        }
    }
}

#[test]
fn expedited_download_matches_cia301_bytes() {
    let mut c = SdoClient::new(11, Duration::from_millis(100));
    let f = c.download(0x6060, 0, &[9], ms(0)).unwrap();
    assert_eq!(f.to_string(), "60B#2F60600009000000");
    let f = c.download(0x1017, 0, &100u16.to_le_bytes(), ms(0));
    assert!(matches!(f, Err(CanopenError::SdoBusy { node: 11, .. })));
    let ans = frame(0x58B, [0x60, 0x60, 0x60, 0, 0, 0, 0, 0]);
    assert_eq!(c.on_frame(&ans, ms(1)), SdoStep::Done);
    assert!(!c.busy());
    let f = c.download(0x1017, 0, &100u16.to_le_bytes(), ms(2)).unwrap();
    assert_eq!(f.to_string(), "60B#2B17100064000000");
    let f4 = SdoClient::new(1, Duration::from_millis(1))
        .download(0x1600, 1, &0x6040_0010u32.to_le_bytes(), ms(0))
        .unwrap();
    assert_eq!(f4.to_string(), "601#2300160110004060");
}

#[test]
fn expedited_upload_reads_the_announced_length() {
    let mut c = SdoClient::new(2, Duration::from_millis(100));
    assert_eq!(
        c.upload(0x6041, 0, ms(0)).unwrap().to_string(),
        "602#4041600000000000"
    );
    let ans = frame(0x582, [0x4B, 0x41, 0x60, 0x00, 0x37, 0x02, 0xAA, 0xBB]);
    assert_eq!(c.on_frame(&ans, ms(1)), SdoStep::Done);
    assert_eq!(c.data(), &[0x37, 0x02]);
    assert_eq!(c.data_u32(), 0x237);
}

#[test]
fn segmented_download_and_upload_round_trip_through_the_server() {
    let mut od = Dict(vec![(0x1008, 0, b"old".to_vec()), (0x2000, 1, vec![0; 4])]);
    let mut s = SdoServer::new(5);
    let mut c = SdoClient::new(5, Duration::from_millis(100));
    let name = b"phonotaxis wheel drive";
    let first = c.download(0x1008, 0, name, ms(0)).unwrap();
    assert_eq!(
        first.to_string(),
        "605#2108100016000000",
        "initiate with size 22"
    );
    let (end, frames) = run(&mut c, &mut s, &mut od, first);
    assert_eq!(end, SdoStep::Done);
    assert_eq!(frames, 1 + 4, "initiate + ceil(22 / 7) segments");
    assert_eq!(od.0[0].2, name.to_vec());
    let first = c.upload(0x1008, 0, ms(0)).unwrap();
    let (end, frames) = run(&mut c, &mut s, &mut od, first);
    assert_eq!(end, SdoStep::Done);
    assert_eq!(frames, 1 + 4);
    assert_eq!(c.data(), name);
    // An expedited upload through the server too.
    let first = c.upload(0x2000, 1, ms(0)).unwrap();
    assert_eq!(run(&mut c, &mut s, &mut od, first).0, SdoStep::Done);
    assert_eq!(c.data(), &[0; 4]);
}

#[test]
fn download_segments_carry_toggle_and_unused_count() {
    let mut c = SdoClient::new(1, Duration::from_millis(100));
    c.download(0x1008, 0, &[1, 2, 3, 4, 5, 6, 7, 8, 9, 10], ms(0))
        .unwrap();
    let s1 = c.on_frame(&frame(0x581, [0x60, 0x08, 0x10, 0, 0, 0, 0, 0]), ms(1));
    assert_eq!(s1, SdoStep::Send(frame(0x601, [0x00, 1, 2, 3, 4, 5, 6, 7])));
    let s2 = c.on_frame(&frame(0x581, [0x20, 0, 0, 0, 0, 0, 0, 0]), ms(2));
    assert_eq!(
        s2,
        SdoStep::Send(frame(0x601, [0x19, 8, 9, 10, 0, 0, 0, 0]))
    );
    let s3 = c.on_frame(&frame(0x581, [0x30, 0, 0, 0, 0, 0, 0, 0]), ms(3));
    assert_eq!(s3, SdoStep::Done);
}

#[test]
fn a_silent_server_times_out_and_the_client_aborts() {
    let mut c = SdoClient::new(3, Duration::from_millis(50));
    c.upload(0x6064, 0, ms(0)).unwrap();
    assert_eq!(c.poll(ms(49)), SdoStep::Wait);
    let SdoStep::Failed { error, abort } = c.poll(ms(50)) else {
        panic!("no timeout");
    };
    assert_eq!(
        error.to_string(),
        "node 3: SDO 6064sub0: no answer within the timeout"
    );
    assert_eq!(abort.unwrap().to_string(), "603#8064600000000405");
    assert!(!c.busy());
}

#[test]
fn a_server_abort_is_reported_with_its_meaning() {
    let mut c = SdoClient::new(3, Duration::from_millis(50));
    c.download(0x6060, 0, &[9], ms(0)).unwrap();
    let ans = frame(0x583, [0x80, 0x60, 0x60, 0x00, 0x30, 0x00, 0x09, 0x06]);
    let SdoStep::Failed { error, abort } = c.on_frame(&ans, ms(1)) else {
        panic!("abort not seen");
    };
    assert!(abort.is_none(), "no abort answers an abort");
    assert!(
        error.to_string().contains("invalid value for parameter"),
        "{error}"
    );
    assert_eq!(error.node(), Some(3));
}

#[test]
fn protocol_errors_abort_with_the_right_code() {
    let mut c = SdoClient::new(4, Duration::from_millis(50));
    c.upload(0x1008, 0, ms(0)).unwrap();
    // Segmented answer, then a segment with the wrong toggle.
    let s = c.on_frame(&frame(0x584, [0x41, 0x08, 0x10, 0, 20, 0, 0, 0]), ms(1));
    assert!(matches!(s, SdoStep::Send(_)));
    let s = c.on_frame(&frame(0x584, [0x10, 1, 2, 3, 4, 5, 6, 7]), ms(2));
    let SdoStep::Failed { abort, .. } = s else {
        panic!("toggle error not seen");
    };
    assert_eq!(
        abort.unwrap().data[4..8],
        abort::TOGGLE_NOT_ALTERNATED.to_le_bytes()
    );
    // An answer for another object.
    c.upload(0x6041, 0, ms(3)).unwrap();
    let s = c.on_frame(&frame(0x584, [0x4B, 0x64, 0x60, 0, 1, 0, 0, 0]), ms(4));
    assert!(matches!(
        s,
        SdoStep::Failed {
            error: CanopenError::SdoProtocol { .. },
            ..
        }
    ));
    // A short frame.
    c.upload(0x6041, 0, ms(5)).unwrap();
    let s = c.on_frame(&Frame::standard(0x584, &[0x4B]).unwrap(), ms(6));
    assert!(matches!(s, SdoStep::Failed { .. }));
    // Oversized upload announced.
    c.upload(0x1008, 0, ms(7)).unwrap();
    let s = c.on_frame(&frame(0x584, [0x41, 0x08, 0x10, 0, 200, 0, 0, 0]), ms(8));
    assert!(matches!(
        s,
        SdoStep::Failed {
            error: CanopenError::SdoTooLong { len: 200, .. },
            ..
        }
    ));
}

#[test]
fn other_nodes_and_idle_frames_are_ignored() {
    let mut c = SdoClient::new(4, Duration::from_millis(50));
    let ans = frame(0x584, [0x60, 0x60, 0x60, 0, 0, 0, 0, 0]);
    assert_eq!(c.on_frame(&ans, ms(0)), SdoStep::Wait, "idle");
    c.download(0x6060, 0, &[3], ms(0)).unwrap();
    let other = frame(0x585, [0x60, 0x60, 0x60, 0, 0, 0, 0, 0]);
    assert_eq!(c.on_frame(&other, ms(1)), SdoStep::Wait);
    assert!(c.busy());
    assert_eq!(c.on_frame(&ans, ms(1)), SdoStep::Done);
}

#[test]
fn the_server_aborts_unknown_objects_and_bad_toggles() {
    let mut od = Dict::default();
    let mut s = SdoServer::new(7);
    let up = frame(0x607, [0x40, 0x00, 0x30, 0x01, 0, 0, 0, 0]);
    let a = s.on_request(&up, &mut od).unwrap();
    assert_eq!(a.to_string(), "587#8000300100000206");
    let seg = frame(0x607, [0x10, 0, 0, 0, 0, 0, 0, 0]);
    let a = s.on_request(&seg, &mut od).unwrap();
    assert_eq!(a.data[0], CS_ABORT, "segment without a transfer");
}
