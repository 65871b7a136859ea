//! Unit tests of the boot sequence against a scripted node (the SDO server
//! of `sdo_server.rs` over a map).

use super::*;
use crate::protocol::can::cia402::abort;
use crate::protocol::can::cia402::nmt::{decode_nmt, encode_heartbeat};
use crate::protocol::can::cia402::sdo::SDO_MAX_LEN;
use crate::protocol::can::cia402::sdo_server::{ObjectDictionary, SdoServer};

fn ms(n: u64) -> Time {
    Time::from_nanos(n * 1_000_000)
}

/// A node that stores whatever is written, except what the test refuses.
struct Node {
    id: u8,
    od: Vec<(u16, u8, Vec<u8>)>,
    missing: Vec<(u16, u8)>,
    read_only_bit: Option<(u16, u8, u32)>,
    server: SdoServer,
    booted: bool,
    silent: bool,
}

struct Od<'a>(
    &'a mut Vec<(u16, u8, Vec<u8>)>,
    &'a [(u16, u8)],
    Option<(u16, u8, u32)>,
);

impl ObjectDictionary for Od<'_> {
    fn read(&self, index: u16, sub: u8, out: &mut [u8; SDO_MAX_LEN]) -> Result<usize, u32> {
        let v = self
            .0
            .iter()
            .find(|e| (e.0, e.1) == (index, sub))
            .map(|e| e.2.clone())
            .ok_or(abort::NO_OBJECT)?;
        let mut w = [0u8; 4];
        w[..v.len().min(4)].copy_from_slice(&v[..v.len().min(4)]);
        let mut x = u32::from_le_bytes(w);
        if let Some((i, s, bits)) = self.2
            && (i, s) == (index, sub)
        {
            x ^= bits;
        }
        out[..v.len()].copy_from_slice(&v);
        out[..v.len().min(4)].copy_from_slice(&x.to_le_bytes()[..v.len().min(4)]);
        Ok(v.len())
    }
    fn write(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), u32> {
        if self.1.contains(&(index, sub)) {
            return Err(abort::NO_SUBINDEX);
        }
        self.0.retain(|e| (e.0, e.1) != (index, sub));
        self.0.push((index, sub, data.to_vec()));
        Ok(())
    }
}

impl Node {
    fn new(id: u8) -> Node {
        Node {
            id,
            od: Vec::new(),
            missing: Vec::new(),
            read_only_bit: None,
            server: SdoServer::new(id),
            booted: false,
            silent: false,
        }
    }

    fn answer(&mut self, f: &Frame) -> Vec<Frame> {
        if self.silent {
            return Vec::new();
        }
        if let Ok((cmd, node)) = decode_nmt(f) {
            if node != self.id && node != 0 {
                return Vec::new();
            }
            return match cmd {
                NmtCommand::ResetCommunication => {
                    self.booted = true;
                    vec![encode_heartbeat(self.id, NmtState::BootUp)]
                }
                NmtCommand::Start => vec![encode_heartbeat(self.id, NmtState::Operational)],
                _ => Vec::new(),
            };
        }
        let mut od = Od(&mut self.od, &self.missing, self.read_only_bit);
        self.server.on_request(f, &mut od).into_iter().collect()
    }
}

/// Runs the boot against `n` until it ends; the frames the host sent.
fn boot(b: &mut BootNode, n: &mut Node) -> Vec<Frame> {
    let mut sent = vec![b.start(ms(0))];
    let mut queue = vec![sent[0]];
    let mut t = 0;
    while b.status() == BootStatus::Booting && t < 10_000 {
        t += 1;
        let mut replies = Vec::new();
        for f in queue.drain(..) {
            replies.extend(n.answer(&f));
        }
        for r in &replies {
            if let Some(f) = b.on_frame(r, ms(t)) {
                sent.push(f);
                queue.push(f);
            }
        }
        if let Some(f) = b.poll(ms(t)) {
            sent.push(f);
            queue.push(f);
        }
    }
    sent
}

#[test]
fn boots_configures_reads_back_and_starts() {
    let c = Cia402Config::default();
    let mut b = BootNode::new(4, &c, 100);
    let mut n = Node::new(4);
    let sent = boot(&mut b, &mut n);
    assert_eq!(b.status(), BootStatus::Operational);
    assert_eq!(sent[0].to_string(), "000#8204", "node-addressed reset comm");
    assert_eq!(
        sent.last().unwrap().to_string(),
        "000#0104",
        "node-addressed start"
    );
    let writes = ConfigPlan::new(4, &c, 100).writes().len();
    // One download and one upload per write, plus the two NMT frames.
    assert_eq!(sent.len(), 2 + 2 * writes);
    let get = |i, s| {
        n.od.iter()
            .find(|e| (e.0, e.1) == (i, s))
            .map(|e| e.2.clone())
    };
    assert_eq!(get(0x6060, 0), Some(vec![9]));
    assert_eq!(get(0x1600, 2), Some(0x60FF_0020u32.to_le_bytes().to_vec()));
    assert_eq!(get(0x1A00, 0), Some(vec![2]));
    assert_eq!(get(0x1017, 0), Some(50u16.to_le_bytes().to_vec()));
    assert_eq!(get(0x1800, 1), Some(0x184u32.to_le_bytes().to_vec()));
    assert_eq!(b.skipped(), 0);
}

#[test]
fn an_optional_object_the_drive_lacks_is_skipped() {
    let mut b = BootNode::new(4, &Cia402Config::default(), 100);
    let mut n = Node::new(4);
    n.missing = vec![(0x1400, 5), (0x6007, 0)];
    boot(&mut b, &mut n);
    assert_eq!(b.status(), BootStatus::Operational);
    assert_eq!(b.skipped(), 2);
}

#[test]
fn a_refused_required_object_fails_naming_node_object_and_meaning() {
    let mut b = BootNode::new(4, &Cia402Config::default(), 100);
    let mut n = Node::new(4);
    n.missing = vec![(0x1A00, 2)];
    boot(&mut b, &mut n);
    let BootStatus::Failed(e) = b.status() else {
        panic!("{:?}", b.status());
    };
    assert_eq!(
        e.to_string(),
        "node 4: SDO 1A00sub2: aborted by the drive, code 06090011 (sub-index does not exist)"
    );
}

#[test]
fn a_read_back_that_differs_fails() {
    let mut b = BootNode::new(4, &Cia402Config::default(), 100);
    let mut n = Node::new(4);
    n.read_only_bit = Some((0x6060, 0, 0x0A));
    boot(&mut b, &mut n);
    let BootStatus::Failed(e) = b.status() else {
        panic!("{:?}", b.status());
    };
    assert_eq!(e.to_string(), "node 4: 6060sub0: read back 0x3, wrote 0x9");
}

#[test]
fn a_cob_id_read_back_ignores_the_devices_rtr_bit() {
    let mut b = BootNode::new(4, &Cia402Config::default(), 100);
    let mut n = Node::new(4);
    // The drive reports "no RTR" (bit 30) in the COB-ID it read back.
    n.read_only_bit = Some((0x1800, 1, 0x4000_0000));
    boot(&mut b, &mut n);
    assert_eq!(b.status(), BootStatus::Operational);
    // But a PDO left invalid (bit 31) is a mismatch.
    let mut b = BootNode::new(4, &Cia402Config::default(), 100);
    let mut n = Node::new(4);
    n.read_only_bit = Some((0x1801, 1, 0x8000_0000));
    boot(&mut b, &mut n);
    assert!(matches!(
        b.status(),
        BootStatus::Failed(CanopenError::ReadBackMismatch {
            index: 0x1801,
            sub: 1,
            ..
        })
    ));
}

#[test]
fn a_node_that_never_boots_times_out() {
    let c = Cia402Config {
        boot_timeout_s: 0.5,
        ..Cia402Config::default()
    };
    let mut b = BootNode::new(9, &c, 100);
    let mut n = Node::new(9);
    n.silent = true;
    boot(&mut b, &mut n);
    let BootStatus::Failed(e) = b.status() else {
        panic!("{:?}", b.status());
    };
    assert_eq!(
        e.to_string(),
        "node 9: boot-up message after NMT reset communication not seen within 500 ms"
    );
}

#[test]
fn a_silent_sdo_server_times_out_and_is_aborted() {
    let mut b = BootNode::new(2, &Cia402Config::default(), 100);
    b.start(ms(0));
    let first = b
        .on_frame(&encode_heartbeat(2, NmtState::BootUp), ms(1))
        .unwrap();
    assert_eq!(first.std_id(), Some(0x602));
    assert_eq!(b.poll(ms(50)), None);
    let abort = b.poll(ms(101)).expect("abort frame");
    assert_eq!(abort.to_string(), "602#8060600000000405");
    assert!(matches!(
        b.status(),
        BootStatus::Failed(CanopenError::SdoTimeout {
            node: 2,
            index: 0x6060,
            sub: 0
        })
    ));
    // Failed stays failed: later frames send nothing.
    assert_eq!(
        b.on_frame(&encode_heartbeat(2, NmtState::BootUp), ms(200)),
        None
    );
}

#[test]
fn a_reset_during_configuration_is_a_fault() {
    let mut b = BootNode::new(2, &Cia402Config::default(), 100);
    b.start(ms(0));
    b.on_frame(&encode_heartbeat(2, NmtState::BootUp), ms(1))
        .unwrap();
    b.on_frame(&encode_heartbeat(2, NmtState::BootUp), ms(2));
    assert!(matches!(
        b.status(),
        BootStatus::Failed(CanopenError::UnexpectedState { .. })
    ));
}
