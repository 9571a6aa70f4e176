#!/usr/bin/env python3
"""Drives the running daemon with Modbus clients that no one here wrote (pymodbus, mbpoll) and
with raw malformed frames, then stops it with SIGTERM. Run by .ci/run after the cargo tests:

    python3 tests/plc_clients.py target/release/treadgauge

Prints one line per check and a closing 'N passed, M failed'; exits non-zero on any failure.
"""
import os
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time

from pymodbus.client import ModbusTcpClient

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PORT = 15020
# A second daemon with `plc.word_order = "cdab"` (low word first in both directions).
CDAB_PORT = 15021
results = {"passed": 0, "failed": 0}


def check(name, ok, detail=""):
    results["passed" if ok else "failed"] += 1
    print(("ok   " if ok else "FAIL ") + name + (f": {detail}" if detail and not ok else ""))


def client(port=PORT):
    c = ModbusTcpClient("127.0.0.1", port=port, timeout=3)
    assert c.connect(), "cannot connect"
    return c


def int32(regs, word_order="big"):
    return ModbusTcpClient.convert_from_registers(regs, data_type=ModbusTcpClient.DATATYPE.INT32, word_order=word_order)


def words(value, data_type, word_order):
    return ModbusTcpClient.convert_to_registers(value, data_type=data_type, word_order=word_order)


def raw_exchange(frame, expect_reply=True):
    """Sends raw bytes on a fresh connection; returns what came back (b'' when closed)."""
    with socket.create_connection(("127.0.0.1", PORT), timeout=3) as s:
        s.sendall(frame)
        try:
            return s.recv(260) if expect_reply else b""
        except (socket.timeout, ConnectionResetError):
            return b""


def mbap(pdu, unit=1, tid=7):
    return struct.pack(">HHHB", tid, 0, len(pdu) + 1, unit) + pdu


def still_serving(port=PORT):
    c = client(port)
    rr = c.read_input_registers(0, count=1)
    c.close()
    return not rr.isError() and rr.registers[0] == 0x0102


def start_daemon(binary, tmp, port, extra=""):
    """Starts `treadgauge run` on the demo replay, serving Modbus on `port`; returns (process, log)."""
    config = os.path.join(tmp, f"treadgauge-{port}.toml")
    with open(config, "w") as f:
        f.write(f'recipe = "{ROOT}/config/recipe-aliquot.toml"\n'
                f'[replay]\nrecording = "{ROOT}/tests/data/demo"\npace = "recorded"\nloop = true\n'
                f'[measure.disparity]\nbaseline_mm = 75.0\nsubpixel_steps = 8\n'
                f'[plc]\nbind = "127.0.0.1:{port}"\n{extra}')
    log = open(os.path.join(tmp, f"daemon-{port}.log"), "w+")
    return subprocess.Popen([binary, "run", "--config", config], stderr=log), log


def stop_daemon(daemon, log, label):
    """SIGTERM, then the exit code and the log's checks."""
    if daemon.poll() is None:
        daemon.send_signal(signal.SIGTERM)
        try:
            code = daemon.wait(timeout=20)
        except subprocess.TimeoutExpired:
            daemon.kill()
            code = None
        check(f"{label}SIGTERM: clean exit", code == 0, f"exit {code}")
    log.seek(0)
    text = log.read()
    check(f"{label}daemon log has one line per piece", "piece 1:" in text and "PASS" in text, text[-2000:])
    check(f"{label}daemon log has no panic message", "panicked" not in text, text[-2000:])


def main():
    binary = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "target/release/treadgauge")
    with tempfile.TemporaryDirectory() as tmp:
        daemon, log = start_daemon(binary, tmp, PORT)
        try:
            run_checks(daemon)
        finally:
            stop_daemon(daemon, log, "")
        daemon, log = start_daemon(binary, tmp, CDAB_PORT, 'word_order = "cdab"\n')
        try:
            run_cdab_checks(daemon)
        finally:
            stop_daemon(daemon, log, "cdab: ")
    print(f"{results['passed']} passed, {results['failed']} failed")
    return 1 if results["failed"] else 0


def run_checks(daemon):
    deadline = time.time() + 20
    while time.time() < deadline:
        try:
            if still_serving():
                break
        except Exception:
            time.sleep(0.2)
    check("daemon serves map_version 0x0102", still_serving())

    # pymodbus as the PLC: three results, read in one request, decoded ABCD, acknowledged.
    c = client()
    consumed, got = 0, []
    deadline = time.time() + 30
    hb = 0
    while len(got) < 3 and time.time() < deadline:
        hb += 1
        c.write_register(1, hb)
        rr = c.read_input_registers(100, count=40)
        if rr.isError():
            check("read result block", False, str(rr))
            break
        r = rr.registers
        if r[1] & 0b10 and r[4] != consumed and r[4] == r[39]:
            got.append((r[4], int32(r[5:7]), r[7], int32(r[12:14]), int32(r[14:16]), int32(r[16:18])))
            consumed = r[4]
            c.write_register(0, consumed)
        else:
            time.sleep(0.05)
    check("pymodbus: three results arrive", len(got) == 3, str(got))
    check("pymodbus: piece_no counts 1, 2, 3", [g[1] for g in got] == [1, 2, 3], str(got))
    dims_ok = all(abs(g[3] - 150_000) < 8_000 and abs(g[4] - 37_000) < 1_000 and abs(g[5] - 26_000) < 500 for g in got)
    check("pymodbus: int32 ABCD dimensions decode to ~150 x 37 x 26 mm", dims_ok, str(got))
    check("pymodbus: third piece fails (4 % too long), first two pass",
          [bool(g[2] & 1) for g in got] == [True, True, False], str(got))
    echo = c.read_input_registers(7, count=1).registers[0]
    check("pymodbus: result_ack_echo shows the last acknowledge", echo == consumed, f"{echo} vs {consumed}")
    mirror = c.read_holding_registers(1000, count=40)
    check("pymodbus: FC03 mirror of IR 0-39", not mirror.isError() and mirror.registers[0] == 0x0102)
    rr = c.read_input_registers(140, count=1)
    check("exception 02 for an address outside the map", rr.isError() and rr.exception_code == 2, str(rr))
    # Map 1.2: the profile block IR 40-99 reads with the result block in one request; the demo's
    # slab recipe leaves it all 0.
    rr = c.read_input_registers(40, count=100)
    check("pymodbus: IR 40-139 in one read, a slab's profile block all 0",
          not rr.isError() and all(w == 0 for w in rr.registers[:60]), str(rr))
    # pymodbus will not send more than 125 registers, so this one goes raw.
    reply = raw_exchange(mbap(bytes([0x04, 0, 100, 0, 126])))
    check("exception 03 for a quantity over 125", reply[7:9] == bytes([0x84, 0x03]), reply.hex())
    rr = c.write_register(1000, 1)
    check("exception 02 for a write to a mirror", rr.isError() and rr.exception_code == 2, str(rr))
    rr = c.write_register(3, 9)
    check("exception 03 for an unknown command", rr.isError() and rr.exception_code == 3, str(rr))
    rr = c.read_coils(0, count=1)
    check("exception 01 for an unsupported function", rr.isError() and rr.exception_code == 1, str(rr))
    c.close()

    # mbpoll, another independent client.
    out = subprocess.run(["mbpoll", "-m", "tcp", "-p", str(PORT), "-a", "1", "-0", "-r", "0", "-c", "1", "-t", "3", "-1", "127.0.0.1"],
                         capture_output=True, text=True, timeout=20)
    check("mbpoll: FC04 reads map_version 258", out.returncode == 0 and "[0]: \t258" in out.stdout, out.stdout + out.stderr)
    out = subprocess.run(["mbpoll", "-m", "tcp", "-p", str(PORT), "-a", "1", "-0", "-r", "1100", "-c", "40", "-t", "4", "-1", "127.0.0.1"],
                         capture_output=True, text=True, timeout=20)
    check("mbpoll: FC03 reads the 40-register result mirror", out.returncode == 0 and "[1139]:" in out.stdout, out.stdout + out.stderr)

    # Raw malformed frames: each is answered (or costs at most its own connection), never decoded.
    reply = raw_exchange(mbap(bytes([0x0F, 0, 0, 0x01, 0x00, 0x01, 0xFF])))  # FC15: quantity 256 > 8 × 1 byte
    check("a malformed FC15 frame is answered with exception 01", reply[7:9] == bytes([0x8F, 0x01]), reply.hex())
    check("after a malformed FC15 frame the daemon serves another connection", still_serving())
    reply = raw_exchange(mbap(bytes([0x10, 0, 0, 0x80, 0x00, 0x00])))  # FC16 with quantity 0x8000
    check("an FC16 with quantity 0x8000 is answered with exception 03", reply[7:9] == bytes([0x90, 0x03]), reply.hex())
    check("after an FC16 with quantity 0x8000 the daemon serves another connection", still_serving())
    reply = raw_exchange(mbap(bytes([0x10, 0, 0, 0, 2, 4, 0, 1])))  # FC16: two words announced, one sent
    check("an FC16 whose byte count disagrees with its data is answered with exception 03",
          reply[7:9] == bytes([0x90, 0x03]), reply.hex())
    raw_exchange(b"\x00\x01\x00\x00\x00\x02", expect_reply=False)  # truncated MBAP header
    raw_exchange(os.urandom(64), expect_reply=False)
    check("after truncated and random bytes the daemon serves another connection", still_serving())
    reply = raw_exchange(mbap(bytes([0x04, 0, 100, 0, 40]), unit=77))
    check("any unit id is answered by default", len(reply) == 9 + 80, reply.hex())
    check("daemon process still alive", daemon.poll() is None)


def run_cdab_checks(daemon):
    """pymodbus decodes and encodes with its own little-word order; nothing here is the daemon's
    code, so a swap the daemon forgets on either path shows as a wrong value."""
    deadline = time.time() + 20
    while time.time() < deadline:
        try:
            if still_serving(CDAB_PORT):
                break
        except Exception:
            time.sleep(0.2)
    check("cdab: daemon serves", still_serving(CDAB_PORT))
    c = client(CDAB_PORT)
    int32_type = ModbusTcpClient.DATATYPE.INT32
    nominal_um = [151_230, 37_450, 26_120]
    block = [7]
    for um in nominal_um:
        block += words(um, int32_type, "little")
    block += [3, 3, 3, 1]
    rr = c.write_registers(10, block)
    check("cdab: recipe written low word first (FC16 HR 10-20)", not rr.isError(), str(rr))
    deadline = time.time() + 10
    status = None
    while time.time() < deadline:
        ir = c.read_input_registers(4, count=3).registers
        if ir[2] == 1 and ir[1] == 0:
            status = ir
            break
        time.sleep(0.05)
    check("cdab: the recipe is applied (IR 5 = 0, IR 6 echoes 1)", status is not None and status[0] == 7,
          str(c.read_input_registers(4, count=3).registers))
    shown = c.read_input_registers(20, count=6).registers
    shown_um = [int32(shown[i:i + 2], "little") for i in (0, 2, 4)]
    check("cdab: IR 20-25 show the nominals low word first", shown_um == nominal_um, f"{shown_um}")
    check("cdab: read high word first they differ (the test sees a swap)",
          [int32(shown[i:i + 2], "big") for i in (0, 2, 4)] != nominal_um)
    tag = 0x0001_2345
    c.write_registers(5, words(tag, ModbusTcpClient.DATATYPE.UINT32, "little"))
    back = c.read_holding_registers(5, count=2).registers
    check("cdab: next_piece_tag reads back as written (HR 5-6)", back == [0x2345, 0x0001], str(back))

    consumed, got = 0, []
    deadline = time.time() + 30
    hb = 0
    # Results published before the tag was written carry 0: read on until a tagged one comes.
    while (len(got) < 2 or not any(g["tag"] for g in got)) and time.time() < deadline:
        hb += 1
        c.write_register(1, hb)
        r = c.read_input_registers(100, count=40).registers
        if r[1] & 0b10 and r[4] != consumed and r[4] == r[39]:
            got.append({
                "piece_no": int32(r[5:7], "little"),
                "mm": [int32(r[i:i + 2], "little") / 1000 for i in (12, 14, 16)],
                "tag": ModbusTcpClient.convert_from_registers(r[30:32], data_type=ModbusTcpClient.DATATYPE.UINT32,
                                                              word_order="little"),
                "timestamp_s": ModbusTcpClient.convert_from_registers(r[32:36], data_type=ModbusTcpClient.DATATYPE.UINT64,
                                                                      word_order="little") / 1e6,
                "nominal_dev_um": int32(r[18:20], "little") - (int32(r[12:14], "little") - nominal_um[0]),
            })
            consumed = r[4]
            c.write_register(0, consumed)
        else:
            time.sleep(0.05)
    c.close()
    check("cdab: results arrive, one of them tagged", len(got) >= 2 and any(g["tag"] for g in got), str(got))
    check("cdab: piece_no decodes low word first (1, 2, ...)",
          [g["piece_no"] for g in got] == list(range(1, len(got) + 1)), str(got))
    check("cdab: dimensions decode to ~150 x 37 x 26 mm",
          all(abs(g["mm"][0] - 150) < 8 and abs(g["mm"][1] - 37) < 1 and abs(g["mm"][2] - 26) < 0.5 for g in got), str(got))
    check("cdab: the deviation is against the nominal written low word first",
          all(g["nominal_dev_um"] == 0 for g in got), str(got))
    check("cdab: the tag written low word first is latched", all(g["tag"] in (0, tag) for g in got), str(got))
    check("cdab: timestamp_us (64 bit, word-reversed) is within an hour of now",
          all(abs(g["timestamp_s"] - time.time()) < 3600 for g in got), str(got))
    check("cdab: daemon process still alive", daemon.poll() is None)


if __name__ == "__main__":
    sys.exit(main())
