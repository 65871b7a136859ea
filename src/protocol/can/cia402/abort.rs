//! SDO abort codes (CiA 301 table 22) and their meanings.
//!
//! Purpose: an abort from a drive is shown to the operator with what it
//! means, not just as a number. Unknown codes (manufacturer-specific or
//! newer) are "unknown abort code"; the number is always shown beside it.

/// Toggle bit not alternated.
pub(crate) const TOGGLE_NOT_ALTERNATED: u32 = 0x0503_0000;
/// SDO protocol timed out.
pub(crate) const TIMED_OUT: u32 = 0x0504_0000;
/// Client/server command specifier not valid or unknown.
pub(crate) const BAD_COMMAND: u32 = 0x0504_0001;
/// Out of memory.
pub(crate) const OUT_OF_MEMORY: u32 = 0x0504_0005;
/// Unsupported access to an object.
pub(crate) const UNSUPPORTED_ACCESS: u32 = 0x0601_0000;
/// Attempt to write a read-only object.
pub(crate) const READ_ONLY: u32 = 0x0601_0002;
/// Object does not exist in the object dictionary.
pub(crate) const NO_OBJECT: u32 = 0x0602_0000;
/// Data type does not match, length of service parameter does not match.
pub(crate) const LENGTH_MISMATCH: u32 = 0x0607_0010;
/// Sub-index does not exist.
pub(crate) const NO_SUBINDEX: u32 = 0x0609_0011;
/// Invalid value for parameter (download only).
pub(crate) const INVALID_VALUE: u32 = 0x0609_0030;
/// General error.
pub(crate) const GENERAL: u32 = 0x0800_0000;
/// Data cannot be transferred or stored because of the present device state.
pub(crate) const DEVICE_STATE: u32 = 0x0800_0022;

const TABLE: [(u32, &str); 31] = [
    (TOGGLE_NOT_ALTERNATED, "toggle bit not alternated"),
    (TIMED_OUT, "SDO protocol timed out"),
    (BAD_COMMAND, "command specifier not valid or unknown"),
    (0x0504_0002, "invalid block size"),
    (0x0504_0003, "invalid sequence number"),
    (0x0504_0004, "CRC error"),
    (OUT_OF_MEMORY, "out of memory"),
    (UNSUPPORTED_ACCESS, "unsupported access to an object"),
    (0x0601_0001, "attempt to read a write-only object"),
    (READ_ONLY, "attempt to write a read-only object"),
    (NO_OBJECT, "object does not exist in the object dictionary"),
    (0x0604_0041, "object cannot be mapped to the PDO"),
    (
        0x0604_0042,
        "number and length of the objects to be mapped would exceed the PDO length",
    ),
    (0x0604_0043, "general parameter incompatibility"),
    (
        0x0604_0047,
        "general internal incompatibility in the device",
    ),
    (0x0606_0000, "access failed due to a hardware error"),
    (LENGTH_MISMATCH, "data type or length does not match"),
    (0x0607_0012, "data type does not match, length too high"),
    (0x0607_0013, "data type does not match, length too low"),
    (NO_SUBINDEX, "sub-index does not exist"),
    (INVALID_VALUE, "invalid value for parameter"),
    (0x0609_0031, "value of parameter written too high"),
    (0x0609_0032, "value of parameter written too low"),
    (0x0609_0036, "maximum value is less than minimum value"),
    (0x060A_0023, "resource not available: SDO connection"),
    (GENERAL, "general error"),
    (
        0x0800_0020,
        "data cannot be transferred or stored to the application",
    ),
    (
        0x0800_0021,
        "data cannot be transferred or stored because of local control",
    ),
    (
        DEVICE_STATE,
        "data cannot be transferred or stored because of the present device state",
    ),
    (
        0x0800_0023,
        "object dictionary not present or its generation failed",
    ),
    (0x0800_0024, "no data available"),
];

/// The CiA 301 meaning of an SDO abort code.
pub(crate) fn abort_meaning(code: u32) -> &'static str {
    TABLE
        .iter()
        .find(|(c, _)| *c == code)
        .map_or("unknown abort code", |(_, m)| m)
}

/// Whether an abort on a write says the object or sub-index is not offered
/// by the device (so an optional setting can be skipped).
pub(crate) fn is_not_offered(code: u32) -> bool {
    matches!(code, NO_OBJECT | NO_SUBINDEX | UNSUPPORTED_ACCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_codes_have_their_meaning_and_others_say_unknown() {
        assert_eq!(
            abort_meaning(0x0602_0000),
            "object does not exist in the object dictionary"
        );
        assert_eq!(abort_meaning(TIMED_OUT), "SDO protocol timed out");
        assert_eq!(
            abort_meaning(0x0609_0031),
            "value of parameter written too high"
        );
        assert_eq!(abort_meaning(0x1234_5678), "unknown abort code");
        let mut codes: Vec<u32> = TABLE.iter().map(|e| e.0).collect();
        codes.sort_unstable();
        codes.dedup();
        assert_eq!(codes.len(), TABLE.len(), "no code twice");
    }

    #[test]
    fn the_error_message_names_node_object_code_and_meaning() {
        let e = super::super::CanopenError::SdoAbort {
            node: 3,
            index: 0x6060,
            sub: 0,
            code: INVALID_VALUE,
        };
        assert_eq!(
            e.to_string(),
            "node 3: SDO 6060sub0: aborted by the drive, code 06090030 (invalid value for parameter)"
        );
    }
}
