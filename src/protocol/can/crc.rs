//! CRC-8/SAE-J1850 and the end-to-end checksum of the `phonotaxis` profile.
//!
//! Algorithm: CRC-8/SAE-J1850 (AUTOSAR's E2E profile 1/2 CRC): polynomial
//! 0x1D, initial value 0xFF, no reflection, final XOR 0xFF; check value 0x4B
//! for the ASCII bytes `123456789`. Table-driven (256-byte table built at
//! compile time).
//!
//! The frame checksum ([`frame_crc`]) runs over the 11-bit identifier as two
//! little-endian bytes (`id & 0xFF`, `id >> 8`) followed by data bytes 0–6;
//! the result goes into byte 7. Covering the identifier means a frame copied
//! onto another identifier (a misconfigured node, a gateway bug) fails the
//! check, as AUTOSAR's "data ID" does.

const POLY: u8 = 0x1D;

const TABLE: [u8; 256] = {
    let mut t = [0u8; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u8;
        let mut bit = 0;
        while bit < 8 {
            c = if c & 0x80 != 0 {
                (c << 1) ^ POLY
            } else {
                c << 1
            };
            bit += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
};

#[cfg(test)]
/// CRC-8/SAE-J1850 of `bytes`.
pub(crate) fn crc8_sae_j1850(bytes: &[u8]) -> u8 {
    finish(update(0xFF, bytes))
}

fn update(mut crc: u8, bytes: &[u8]) -> u8 {
    for &b in bytes {
        crc = TABLE[usize::from(crc ^ b)];
    }
    crc
}

const fn finish(crc: u8) -> u8 {
    crc ^ 0xFF
}

/// The checksum byte of a `phonotaxis` frame: CRC-8/SAE-J1850 over the
/// identifier (two bytes, little-endian) and `data[0..7]`.
pub fn frame_crc(id: u16, data: &[u8; 8]) -> u8 {
    let [lo, hi] = (id & 0x7FF).to_le_bytes();
    finish(update(update(0xFF, &[lo, hi]), &data[..7]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_answer() {
        // The catalogued check value of CRC-8/SAE-J1850.
        assert_eq!(crc8_sae_j1850(b"123456789"), 0x4B);
        // Empty input: init 0xFF xor-out 0xFF.
        assert_eq!(crc8_sae_j1850(&[]), 0x00);
    }

    #[test]
    fn table_matches_bitwise_definition() {
        fn bitwise(bytes: &[u8]) -> u8 {
            let mut c = 0xFFu8;
            for &b in bytes {
                c ^= b;
                for _ in 0..8 {
                    c = if c & 0x80 != 0 {
                        (c << 1) ^ 0x1D
                    } else {
                        c << 1
                    };
                }
            }
            c ^ 0xFF
        }
        for n in 0..=255u8 {
            let v = [n, n.wrapping_mul(7), 0x55, n ^ 0xA5];
            assert_eq!(crc8_sae_j1850(&v), bitwise(&v));
        }
    }

    #[test]
    fn frame_crc_covers_id_and_first_seven_bytes_only() {
        let d = [1, 2, 3, 4, 5, 6, 7, 0xEE];
        let c = frame_crc(0x100, &d);
        assert_eq!(c, crc8_sae_j1850(&[0x00, 0x01, 1, 2, 3, 4, 5, 6, 7]));
        assert_ne!(c, frame_crc(0x101, &d));
        let mut d2 = d;
        d2[7] = 0;
        assert_eq!(c, frame_crc(0x100, &d2));
        d2[6] ^= 1;
        assert_ne!(c, frame_crc(0x100, &d2));
    }
}
