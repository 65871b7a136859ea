"""Two CiA 402 wheel drives built on the Python `canopen` package (pinned in
scripts/setup's venv), for tests/it/protocol_cia402_peer.rs.

Nobody here wrote the parts that matter: canopen's LocalNode holds the
object dictionary read from tests/canopen/cia402_drive.eds, its SdoServer
answers every SDO transfer (expedited and segmented), and its NmtSlave takes
the NMT commands. On top sits what the package leaves to the application
(as the issue asks, "a small CiA 402 state machine"): the boot-up message
after a reset, the heartbeat, the RPDO and TPDO exchange as the
*configured* mapping in the LocalNode's data store says (so the master's
SDO configuration is what makes the PDOs work), and the CiA 402 power state
machine driven by the controlword.

Three ways to run it:
    cia402_peer.py EDS NODE NODE                  pipe, simulated time
    cia402_peer.py --bus vcan0 EDS NODE NODE      a SocketCAN bus, real time
    cia402_peer.py --decode LOG EDS NODE NODE     decode a `candump -L` log

On a bus (tests/hil_cia402_peer.rs, in the VM rig), python-can's socketcan
interface carries the frames, with kernel filters for what a drive hears
(NMT, SYNC, RPDO1 and SDO requests of its nodes); time is the monotonic
clock in ms since the start, the drives step once per loop with the time
elapsed. A line `Q` on stdin ends the run once the frames already on the
bus are handled, and prints the same summary, with `reset_ms` (the first
NMT reset heard) and `lag_ms` (median and largest time from a frame's
kernel receive timestamp to its handling: how far behind the drives ran).

--decode replays a log through fresh drives: the master's frames go into
the package as if received (so its SDO server rebuilds the configured
mapping), the drives' own are only described; it prints one JSON object,
{"decoded": [...]} with the same lines as the summary's.

On the pipe, time is simulated (the Rust side owns the clock). Lines in:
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

ARGS = sys.argv[1:]
MODE = None
if ARGS and ARGS[0] in ("--bus", "--decode"):
    MODE, TARGET, ARGS = ARGS[0], ARGS[1], ARGS[2:]
EDS = ARGS[0]
NODE_IDS = [int(a) for a in ARGS[1:]]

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
        self.cache = {}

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
            self.cache.clear()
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
        if 0x1000 <= index < 0x2000:
            self.cache.clear()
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
    # Read through a cache that every write to 0x1000-0x1FFF (by SDO, or a
    # reset) clears: the drive does the least per frame.
    def param(self, index, sub=0):
        key = ("param", index, sub)
        if key not in self.cache:
            self.cache[key] = self.get(index, sub)
        return self.cache[key]

    def mapping(self, map_index):
        key = ("map", map_index)
        if key not in self.cache:
            n = self.param(map_index, 0)
            self.cache[key] = [self.param(map_index, k + 1) for k in range(n)]
        return self.cache[key]

    def cob(self, comm_index):
        key = ("cob", comm_index)
        if key not in self.cache:
            c = self.param(comm_index, 1)
            self.cache[key] = None if c & 0x80000000 else c & 0x7FF
        return self.cache[key]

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
        if v == 0 and self.get(0x606C) == 0:
            return  # at rest: nothing changes (the drive does the least)
        self.put(0x606C, 0, v)
        self.position += v / 60.0 * 4096.0 * dt_s  # rpm -> counts
        self.put(0x6064, 0, int(self.position))

    def timed(self, ms, send):
        if self.nmt_state() == 0:
            return
        period = self.param(0x1017)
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
            tx_type, timer = self.param(0x1800 + n, 2), self.param(0x1800 + n, 5)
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
            if cob is not None and 1 <= self.param(0x1800 + n, 2) <= 240:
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


def make_drives():
    """The drives on a network whose frames collect in a PipeBus."""
    pipe = PipeBus()
    network = canopen.Network(pipe)
    network.is_connected = True
    return pipe, network, [Drive(network, n) for n in NODE_IDS]


def from_master(can_id, data):
    """Is this frame the master's (what a drive hears)?"""
    return can_id in (0, 0x80) or any(can_id in (0x200 + n, 0x600 + n) for n in NODE_IDS)


def on_master_frame(drives, network, can_id, data, ms, send):
    """A frame of the master reaches the drives."""
    if can_id == 0x80:
        for d in drives:
            d.on_sync(send)
    for d in drives:
        if d.nmt_state() == 5 and d.cob(0x1400) == can_id:
            d.on_rpdo(data)
    network.notify(can_id, bytearray(data), ms / 1000.0)


def summary(drives, candump, decoded, extra):
    out = {"nodes": {}, "candump": candump, "decoded": decoded}
    out.update(extra)
    for d in drives:
        out["nodes"][str(d.id)] = {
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
    return out


def run_bus(channel):
    """The drives on a SocketCAN bus, in real time, until `Q` on stdin.

    Python in the rig's emulated machine is slow, so the loop does the
    least per frame: the drives' work, and the frame kept raw (the
    candump lines are formatted at the end; the decoding is done on the
    real candump by --decode). The drives step every STEP_S (10 ms: the
    heartbeat is 50 ms) and the loop sleeps in select() in between; it
    handles at most BATCH frames between two steps, so a busy bus delays
    the heartbeat by a batch, never starves it.
    """
    import os
    import select
    import time

    import can

    BATCH = 16
    STEP_S = 0.01
    filters = [{"can_id": i, "can_mask": 0x7FF} for i in (0, 0x80)]
    for n in NODE_IDS:
        filters += [{"can_id": 0x200 + n, "can_mask": 0x7FF}, {"can_id": 0x600 + n, "can_mask": 0x7FF}]
    bus = can.Bus(interface="socketcan", channel=channel, can_filters=filters)
    pipe, network, drives = make_drives()
    frames = []  # (ms, who, id, data)
    t0 = time.monotonic()
    stepped = t0
    reset_ms = None

    def now_ms():
        return int((time.monotonic() - t0) * 1000)

    def send(can_id, data):
        pipe.out.append((can_id, bytes(data)))

    def flush(ms):
        for can_id, data in pipe.out:
            frames.append((ms, "drive ", can_id, data))
            bus.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))
        pipe.out.clear()

    stdin = sys.stdin.fileno()
    print("ready", flush=True)
    next_step = t0
    quitting = False
    lags = []  # s from the kernel's receive time to the drives' handling
    while True:
        t = time.monotonic()
        if t >= next_step:
            # The drives' own time: motion, heartbeat, timed TPDOs.
            ms = now_ms()
            dt, stepped = t - stepped, t
            for d in drives:
                d.now_ms = ms
                d.drive(dt)
                d.timed(ms, send)
            flush(ms)
            next_step = t + STEP_S
        watch = [bus] if quitting else [bus, stdin]
        ready, _, _ = select.select(watch, [], [], max(0.0, next_step - time.monotonic()))
        if stdin in ready:
            # `Q`, or the end of stdin: first catch up with what is on the
            # bus already (Python in an emulated machine lags), then stop.
            os.read(stdin, 4096)
            quitting = True
            continue
        if quitting and bus not in ready:
            break
        for _ in range(BATCH if bus in ready else 0):
            msg = bus.recv(timeout=0)
            if msg is None:
                break
            lags.append(time.time() - msg.timestamp)
            can_id, data = msg.arbitration_id, bytes(msg.data)
            ms = now_ms()
            for d in drives:
                d.now_ms = ms
            frames.append((ms, "master", can_id, data))
            if can_id == 0 and len(data) == 2 and data[0] in (129, 130) and reset_ms is None:
                reset_ms = ms
            on_master_frame(drives, network, can_id, data, ms, send)
            flush(ms)
    bus.shutdown()
    candump = [f"({ms / 1000:.3f}) {channel} {i:03X}#{d.hex().upper()}" for ms, _, i, d in frames]
    lags.sort()
    lag_ms = {"median": 1000 * lags[len(lags) // 2], "max": 1000 * lags[-1]} if lags else None
    extra = {"reset_ms": reset_ms, "lag_ms": lag_ms, "cpu_s": time.process_time(),
             "wall_s": time.monotonic() - t0, "frames_in": len(lags)}
    print(json.dumps(summary(drives, candump, [], extra)))


def decode_log(path):
    """A `candump -L` log, decoded by replaying it through fresh drives."""
    pipe, network, drives = make_drives()
    decoded, t_first = [], None
    for line in open(path):
        parts = line.split()
        if len(parts) < 3 or "#" not in parts[2]:
            continue
        t = float(parts[0].strip("()"))
        t_first = t if t_first is None else t_first
        ms = int(round((t - t_first) * 1000))
        fid, hexdata = parts[2].split("#", 1)
        can_id, data = int(fid, 16), bytes.fromhex(hexdata)
        if can_id > 0x7FF:
            continue
        master = from_master(can_id, data)
        if not master and describe(drives, can_id, data) == "other":
            continue
        decoded.append(f"{ms:6d} ms {'master' if master else 'drive '} {describe(drives, can_id, data)}")
        if master:
            for d in drives:
                d.now_ms = ms
            on_master_frame(drives, network, can_id, data, ms, lambda *a: None)
        pipe.out.clear()
    print(json.dumps({"decoded": decoded}))


def main():
    bus, network, drives = make_drives()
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
            on_master_frame(drives, network, can_id, data, ms, send)
        elif parts[0] == "T":
            for d in drives:
                d.drive(0.001)
                d.timed(ms, send)
        flush()

    print(json.dumps(summary(drives, candump, decoded, {})))


if __name__ == "__main__":
    if MODE == "--bus":
        run_bus(TARGET)
    elif MODE == "--decode":
        decode_log(TARGET)
    else:
        main()
