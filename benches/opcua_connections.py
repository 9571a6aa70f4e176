#!/usr/bin/env python3
"""Idle TCP connections to the OPC UA port against the Modbus client beside them (issue 31;
a measurement, not a test). async-opcua caps sessions (20) and closes a connection that sends
no HELLO within 5 s, but counts no connections: CONNECTIONS idle sockets, each reopened when
the server closes it, are held for SECONDS against a replaying daemon run under
`prlimit --nofile=NOFILE` (LimitNOFILE of a small unit). Meanwhile a Modbus client, in a
thread of its own, connects afresh every second and reads IR 104 (result_seq): the figures
are the Modbus reads answered and failed, the fresh connections refused, the seqs seen (the
verdicts flowing), the daemon's open descriptors and what its log says of them; before the
flood as a baseline.

usage: opcua_connections.py [BINARY=target/release/treadgauge] [CONNECTIONS=2000] [SECONDS=20] [NOFILE=1024]
"""
import os
import resource
import select
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time

from pymodbus.client import ModbusTcpClient

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OPCUA_PORT, MODBUS_PORT = 14842, 15042
binary = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "target/release/treadgauge")
connections = int(sys.argv[2]) if len(sys.argv) > 2 else 2000
seconds = float(sys.argv[3]) if len(sys.argv) > 3 else 20.0
nofile = int(sys.argv[4]) if len(sys.argv) > 4 else 1024


def start_daemon(tmp):
    users = os.path.join(tmp, "opcua-users")
    with open(users, "w") as f:
        f.write("mes:bench-pw\n")
    config = os.path.join(tmp, "treadgauge.toml")
    with open(config, "w") as f:
        f.write(f'recipe = "{ROOT}/config/recipe-aliquot.toml"\n'
                f'[replay]\nrecording = "{ROOT}/tests/data/demo"\npace = "recorded"\nloop = true\n'
                f'[measure.disparity]\nbaseline_mm = 75.0\nsubpixel_steps = 8\n'
                f'[plc]\nbind = "127.0.0.1:{MODBUS_PORT}"\nbuffered = false\n'
                f'[opcua]\nbind = "127.0.0.1:{OPCUA_PORT}"\nusers_file = "{users}"\n'
                f'pki_dir = "{tmp}/pki"\n')
    log = open(os.path.join(tmp, "daemon.log"), "w+")
    daemon = subprocess.Popen(["prlimit", f"--nofile={nofile}:{nofile}", binary, "run",
                               "--config", config], stderr=log)
    return daemon, log


def fds(pid):
    try:
        return len(os.listdir(f"/proc/{pid}/fd"))
    except OSError:
        return -1


class ModbusProbe(threading.Thread):
    """A fresh connection every second, reading IR 104 ten times in it."""

    def __init__(self):
        super().__init__(daemon=True)
        self.ok = self.failed = self.refused = 0
        self.seqs = set()
        self.stop = False

    def run(self):
        while not self.stop:
            c = ModbusTcpClient("127.0.0.1", port=MODBUS_PORT, timeout=1, retries=0)
            if not c.connect():
                self.refused += 1
                time.sleep(1)
                continue
            for _ in range(10):
                try:
                    r = c.read_input_registers(104, count=1)
                    if r.isError():
                        self.failed += 1
                    else:
                        self.ok += 1
                        self.seqs.add(r.registers[0])
                except Exception:  # noqa: BLE001 - a timeout or a reset counts as failed
                    self.failed += 1
                time.sleep(0.1)
            c.close()


def probe(pid, label, duration, flood=None):
    p = ModbusProbe()
    p.start()
    t0 = time.monotonic()
    peak_fds = fds(pid)
    while time.monotonic() - t0 < duration:
        if flood:
            flood()
        else:
            time.sleep(0.2)
        peak_fds = max(peak_fds, fds(pid))
    p.stop = True
    p.join()
    print(f"| {label} | {duration:.0f} | {p.ok} | {p.failed} | {p.refused} | {len(p.seqs)} | {peak_fds} |")
    sys.stdout.flush()


def main():
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    resource.setrlimit(resource.RLIMIT_NOFILE, (hard, hard))
    with tempfile.TemporaryDirectory() as tmp:
        daemon, log = start_daemon(tmp)
        try:
            for _ in range(100):
                try:
                    socket.create_connection(("127.0.0.1", OPCUA_PORT), timeout=1).close()
                    break
                except OSError:
                    time.sleep(0.2)
            time.sleep(2)
            pid = daemon.pid
            print(f"load: {os.getloadavg()}; daemon under prlimit --nofile={nofile}")
            print("| phase | s | Modbus reads ok | failed | connects refused | seqs seen | daemon fds (peak) |")
            print("|---|---|---|---|---|---|---|")
            probe(pid, "no flood", seconds)

            socks = []
            stats = {"opened": 0, "failed": 0, "closed_by_server": 0}

            def top_up():
                while len(socks) < connections:
                    s = socket.socket()
                    s.setblocking(False)
                    try:
                        s.connect(("127.0.0.1", OPCUA_PORT))
                    except BlockingIOError:
                        pass
                    except OSError:
                        stats["failed"] += 1
                        s.close()
                        break
                    socks.append(s)
                    stats["opened"] += 1

            def flood():
                top_up()
                poller = select.poll()  # select() takes no descriptor over 1023
                by_fd = {s.fileno(): s for s in socks}
                for fd in by_fd:
                    poller.register(fd, select.POLLIN)
                for fd, _ in poller.poll(100):
                    s = by_fd[fd]
                    try:
                        data = s.recv(64)
                    except OSError:
                        data = b""
                    if not data:
                        stats["closed_by_server"] += 1
                        socks.remove(s)
                        s.close()

            probe(pid, f"{connections} idle OPC UA connections held", seconds, flood)
            for s in socks:
                s.close()
            print(f"\nflood: {stats['opened']} connections opened, {stats['failed']} failed to open, "
                  f"{stats['closed_by_server']} closed by the server")
            time.sleep(6)
            probe(pid, "after the flood", seconds / 2)
        finally:
            daemon.send_signal(signal.SIGTERM)
            try:
                daemon.wait(timeout=20)
            except subprocess.TimeoutExpired:
                daemon.kill()
            log.seek(0)
            text = log.read()
            lines = [l for l in text.splitlines() if "Too many open files" in l or "EMFILE" in l
                     or "panicked" in l or " ERROR " in l]
            print(f"daemon log: {len(lines)} lines of EMFILE / ERROR / panic")
            for l in lines[:5]:
                print("  " + l[:300])


if __name__ == "__main__":
    main()
