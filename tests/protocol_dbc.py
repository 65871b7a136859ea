"""Decodes CAN frames with a DBC (config/phonotaxis.dbc, config/odrive.dbc)
through cantools, for the cross-checks in tests/it/protocol_dbc.rs.

stdin:  {"dbc": PATH, "frames": [{"id": INT, "data": HEX}, ...]}
stdout: {"messages": [{"id", "name", "length", "cycle_time_ms"}, ...],
         "decoded": [{"name", "signals": {...}, "crc_ok": bool}, ...]}

Signals are decoded with scaling and without value tables (raw codes stay
numbers). crc_ok recomputes the phonotaxis profile's CRC-8/SAE-J1850 with
crccheck (a cantools dependency), an implementation independent of the Rust
codec; it is null for frames shorter than 8 bytes (ODrive commands).
"""

import json
import sys

import cantools
from crccheck.crc import Crc8SaeJ1850


def main() -> None:
    req = json.load(sys.stdin)
    db = cantools.database.load_file(req["dbc"], strict=True)
    messages = [
        {
            "id": m.frame_id,
            "name": m.name,
            "length": m.length,
            "cycle_time_ms": m.cycle_time,
        }
        for m in db.messages
    ]
    decoded = []
    for f in req["frames"]:
        data = bytes.fromhex(f["data"])
        msg = db.get_message_by_frame_id(f["id"])
        signals = msg.decode(data, decode_choices=False, scaling=True)
        crc_input = bytes([f["id"] & 0xFF, (f["id"] >> 8) & 0x07]) + data[:7]
        decoded.append(
            {
                "name": msg.name,
                "signals": signals,
                "crc_ok": (
                    Crc8SaeJ1850.calc(crc_input) == data[7] if len(data) == 8 else None
                ),
            }
        )
    json.dump({"messages": messages, "decoded": decoded}, sys.stdout)


if __name__ == "__main__":
    main()
