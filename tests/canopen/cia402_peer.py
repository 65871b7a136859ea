"""Two CiA 402 wheel drives built on the Python `canopen` package (pinned in
scripts/setup's venv), for tests/protocol_cia402_peer.rs.

Nobody here wrote the parts that matter: canopen's LocalNode holds the
object dictionary read from tests/canopen/cia402_drive.eds, its SdoServer
answers every SDO transfer (expedited and segmented), and its NmtSlave takes
the NMT commands. On top sits what the package leaves to the application
(as the issue asks, "a small CiA 402 state machine"): the boot-up message
after a reset, the heartbeat, the RPDO and TPDO exchange as the
*configured* mapping in the LocalNode's data store says (so the master's
SDO configuration is what makes the PDOs work), and the CiA 402 power state
machine driven by the controlword.

The bus is a pair of pipes, on simulated time (the Rust side owns the
clock). Lines in:
    F <ms> <id hex> <data hex>   a frame on the bus at <ms>
    T <ms>                       time advances to <ms>: timed output
    Q                            quit: print the summary
After each F or T line the peer writes the frames it sends, one
`F <id hex> <data hex>` line each, then a line `.`. On Q it writes one JSON
object: per node the NMT state, the CiA 402 state, the objects the master
configured, when operation was first enabled, the largest target velocity
seen; and the whole exchange as candump lines, each decoded with the
package's object dictionary (object names, NMT states, PDO contents).
"""

import json
import struct
import sys

import canopen
from canopen.objectdictionary import ODRecord, ODArray

EDS = sys.argv[1]
NODE_IDS = [int(a) for a in sys.argv[2:]]

SW = {"switch on disabled": 0x40, "ready to switch on": 0x21,
      "switched on": 0x23, "operation enabled": 0x27,
      "quick stop active": 0x07, "fault": 0x08}
NMT_NAMES = {0: "INITIALISING", 4: "STOPPED", 5: "OPERATIONAL", 127: "PRE-OPERATIONAL"}
NMT_CMDS = {1: "start", 2: "stop", 128: "enter pre-operational", 129: "reset node",
            130: "reset communication"}


class PipeBus:
    """What canopen.Network needs of a python-can bus: `send`."""

    def __init__(self):
        self.out = []

    def send(self, msg, timeout=None):
        self.out.append((msg.arbitration_id, bytes(msg.data)))


class Drive:
    def __init__(self, network, node_id):
        self.id = node_id
        self.node = canopen.LocalNode(node_id, canopen.import_od(EDS, node_id))
        self.od = self.node.object_dictionary
        # Timed services are ours (simulated time), not the package's threads.
        self.node.nmt.start_heartbeat = lambda ms: None
        self.node.nmt.stop_heartbeat = lambda: None
        self.node.nmt.update_heartbeat = lambda: None
        network.add_node(self.node)
        network.subscribe(0, self.on_nmt)
        self.node.add_write_callback(self.on_write)
        self.state = "switch on disabled"
        self.put(0x6041, 0, SW[self.state] | 0x0200)
        self.next_hb = None
        self.next_tpdo = {}
        self.position = 0.0
        self.enabled_ms = None
        self.now_ms = 0
        self.max_target = 0
        self.log = []

    # -- NMT: the package sets the state; a reset needs our boot-up -------
    def on_nmt(self, can_id, data, ts):
        cmd, node = struct.unpack_from("BB", data)
        if node not in (0, self.id):
            return
        if cmd in (129, 130):
            # Reset: communication parameters back to the EDS defaults, then
            # pre-operational with a boot-up message.
            for index in list(self.node.data_store):
                if index < 0x2000:
                    del self.node.data_store[index]
            self.node.nmt._state = 127
            self.node.network.send_message(0x700 + self.id, [0])
            self.next_hb = None
            self.next_tpdo = {}

    def nmt_state(self):
        return self.node.nmt._state

    def get(self, index, sub=0):
        obj = self.od[index]
        if isinstance(obj, (ODRecord, ODArray)):
            obj = obj[sub]
        return obj.decode_raw(self.node.get_data(index, sub))

    def opt(self, index, sub=0):
        """`get`, or None where this drive's dictionary lacks the object."""
        try:
            return self.get(index, sub)
        except (KeyError, canopen.SdoAbortedError):
            return None

    def put(self, index, sub, value):
        obj = self.od[index]
        if isinstance(obj, (ODRecord, ODArray)):
            obj = obj[sub]
        self.node.set_data(index, sub, obj.encode_raw(value), check_writable=False)

    # -- CiA 402 --------------------------------------------------------
    def on_write(self, index, subindex, od, data):
        if index == 0x6040:
            self.controlword(struct.unpack_from("<H", data)[0])
        elif index == 0x6060:
            self.put(0x6061, 0, struct.unpack_from("<b", data)[0])

    def controlword(self, cw):
        s = self.state
        if s == "fault":
            if cw & 0x80:
                s = "switch on disabled"
        elif cw & 0x02 == 0:
            s = "switch on disabled"  # disable voltage
        elif cw & 0x04 == 0:
            s = "switch on disabled" if s != "operation enabled" else "quick stop active"
        elif cw & 0x8F == 0x06:
            s = "ready to switch on"  # shutdown
        elif cw & 0x8F == 0x07 and s in ("ready to switch on", "operation enabled"):
            s = "switched on"
        elif cw & 0x8F == 0x0F and s in ("switched on", "ready to switch on"):
            s = "operation enabled" if s == "switched on" else "switched on"
        if s == "quick stop active" and cw & 0x02 == 0:
            s = "switch on disabled"
        if s == "operation enabled" and self.enabled_ms is None:
            self.enabled_ms = self.now_ms
        self.state = s
        self.put(0x6041, 0, SW[s] | 0x0200)  # bit 9: remote

    # -- PDOs as configured in the data store ---------------------------
    def mapping(self, map_index):
        n = self.get(map_index, 0)
        return [self.get(map_index, k + 1) for k in range(n)]

    def cob(self, comm_index):
        c = self.get(comm_index, 1)
        return None if c & 0x80000000 else c & 0x7FF

    def on_rpdo(self, data):
        off = 0
        for entry in self.mapping(0x1600):
            index, sub, bits = entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF
            raw = bytes(data[off // 8:(off + bits) // 8])
            off += bits
            self.node.set_data(index, sub, raw, check_writable=True)
            if index == 0x60FF:
                self.max_target = max(self.max_target, abs(self.get(0x60FF)))

    def tpdo(self, n):
        comm, mp = 0x1800 + n, 0x1A00 + n
        data = b""
        for entry in self.mapping(mp):
            index, sub, bits = entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF
            data += self.node.get_data(index, sub)[: bits // 8]
        return self.cob(comm), data

    def drive(self, dt_s):
        v = self.get(0x60FF) if self.state == "operation enabled" else 0
        self.put(0x606C, 0, v)
        self.position += v / 60.0 * 4096.0 * dt_s  # rpm -> counts
        self.put(0x6064, 0, int(self.position))

    def timed(self, ms, send):
        if self.nmt_state() == 0:
            return
        period = self.get(0x1017)
        if period:
            if self.next_hb is None:
                self.next_hb = ms
            if ms >= self.next_hb:
                send(0x700 + self.id, bytes([self.nmt_state()]))
                self.next_hb = ms + period
        if self.nmt_state() != 5:
            return
        for n in (0, 1):
            cob = self.cob(0x1800 + n)
            tx_type, timer = self.get(0x1800 + n, 2), self.get(0x1800 + n, 5)
            if cob is None or tx_type < 0xFE or not timer:
                continue
            due = self.next_tpdo.get(n, ms)
            if ms >= due:
                send(*self.tpdo(n))
                self.next_tpdo[n] = ms + timer

    def on_sync(self, send):
        if self.nmt_state() != 5:
            return
        for n in (0, 1):
            cob = self.cob(0x1800 + n)
            if cob is not None and 1 <= self.get(0x1800 + n, 2) <= 240:
                send(*self.tpdo(n))


def describe(drives, can_id, data):
    """One frame decoded with the package's object dictionary."""
    fn, node = can_id & 0x780, can_id & 0x7F
    d = {x.id: x for x in drives}.get(node)
    if can_id == 0:
        return f"NMT {NMT_CMDS.get(data[0], hex(data[0]))} node {data[1]}"
    if can_id == 0x80:
        return "SYNC"
    if d is None:
        return "other"
    if fn in (0x600, 0x580) and len(data) == 8:
        index, sub = struct.unpack_from("<HB", data, 1)
        who = "request" if fn == 0x600 else "response"
        try:
            obj = d.od[index]
            name = obj.name if not isinstance(obj, (ODRecord, ODArray)) else f"{obj.name}/{obj[sub].name}"
        except KeyError:
            name = "?"
        ccs = data[0] >> 5
        kind = {0x600: {1: "download", 2: "upload", 0: "segment", 3: "segment", 4: "abort"},
                0x580: {3: "download ok", 2: "upload", 0: "segment", 1: "segment ok", 4: "abort"}}[fn].get(ccs, "?")
        if kind.startswith("segment"):
            return f"SDO {who} node {node} {kind}"
        return f"SDO {who} node {node} {kind} 0x{index:04X}.{sub} {name}"
    if fn == 0x700:
        return f"heartbeat node {node} {NMT_NAMES.get(data[0], data[0])}" if data[0] else f"boot-up node {node}"
    if fn == 0x080:
        return f"EMCY node {node}"
    for comm, mp, what in ((0x1400, 0x1600, "RPDO1"), (0x1800, 0x1A00, "TPDO1"), (0x1801, 0x1A01, "TPDO2")):
        if d.cob(comm) == can_id:
            off, parts = 0, []
            for entry in d.mapping(mp):
                index, sub, bits = entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF
                obj = d.od[index]
                parts.append(f"{obj.name}={obj.decode_raw(bytes(data[off // 8:(off + bits) // 8]))}")
                off += bits
            return f"{what} node {node} " + " ".join(parts)
    return "other"


def main():
    bus = PipeBus()
    network = canopen.Network(bus)
    network.is_connected = True
    drives = [Drive(network, n) for n in NODE_IDS]
    candump, decoded, ms = [], [], 0

    def record(direction, can_id, data):
        candump.append(f"({ms / 1000:.3f}) can0 {can_id:03X}#{data.hex().upper()}")
        decoded.append(f"{ms:6d} ms {direction} {describe(drives, can_id, data)}")

    def flush():
        for can_id, data in bus.out:
            record("drive ", can_id, data)
            print(f"F {can_id:X} {data.hex()}")
        bus.out.clear()
        print(".", flush=True)

    def send(can_id, data):
        bus.out.append((can_id, bytes(data)))

    for line in sys.stdin:
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "Q":
            break
        ms = int(parts[1])
        for d in drives:
            d.now_ms = ms
        if parts[0] == "F":
            can_id, data = int(parts[2], 16), bytes.fromhex(parts[3]) if len(parts) > 3 else b""
            record("master", can_id, data)
            if can_id == 0x80:
                for d in drives:
                    d.on_sync(send)
            for d in drives:
                if d.nmt_state() == 5 and d.cob(0x1400) == can_id:
                    d.on_rpdo(data)
            network.notify(can_id, bytearray(data), ms / 1000.0)
        elif parts[0] == "T":
            for d in drives:
                d.drive(0.001)
                d.timed(ms, send)
        flush()

    summary = {"nodes": {}, "candump": candump, "decoded": decoded}
    for d in drives:
        summary["nodes"][str(d.id)] = {
            "nmt": NMT_NAMES.get(d.nmt_state(), d.nmt_state()),
            "cia402": d.state,
            "enabled_ms": d.enabled_ms,
            "max_target_velocity": d.max_target,
            "mode": d.opt(0x6060),
            "heartbeat_ms": d.opt(0x1017),
            "rpdo1_cob": d.opt(0x1400, 1),
            "rpdo1_map": d.mapping(0x1600),
            "tpdo1_cob": d.opt(0x1800, 1),
            "tpdo1_map": d.mapping(0x1A00),
            "tpdo2_cob": d.opt(0x1801, 1),
            "tpdo2_map": d.mapping(0x1A01),
            "tx_types": [d.opt(0x1400, 2), d.opt(0x1800, 2), d.opt(0x1801, 2)],
        }
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
