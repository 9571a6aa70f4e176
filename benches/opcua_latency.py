#!/usr/bin/env python3
"""The targets of issue 31, measured on a replaying daemon (a measurement, not a test):

(a) per piece, from the result appearing over Modbus (a pymodbus poller reading IR 104, the
    result_seq, at 200 Hz in a thread of its own) to the same seq reaching an asyncua client:
    the data change of LastResult.Seq and the piece's ResultEvent; p50 / p99 / max over
    PIECES pieces;
(b) the Modbus verdict latency (IR 138 latency_ms, one per piece) and the daemon's CPU
    (utime + stime from /proc/PID/stat over the window) with no OPC UA client and with one
    subscribed;
(c) the daemon's VmRSS before and after CLIENTS subscribed clients for HOLD seconds.

The daemon runs in latest mode (plc.buffered = false, so IR 104 moves with every piece) with
the demo recording at its recorded pace, looped; the OPC UA server as tests/opcua_client.py
configures it. The client asks for a publishing interval of PUBLISH_MS; the server may revise
it (printed).

usage: opcua_latency.py [BINARY=target/release/treadgauge] [PIECES=100] [CLIENTS=10] [HOLD=60]
"""
import asyncio
import logging
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time

from asyncua import Client, ua
from asyncua.common.events import get_filter_from_event_type
from pymodbus.client import ModbusTcpClient

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OPCUA_PORT, MODBUS_PORT = 14841, 15041
URL = f"opc.tcp://127.0.0.1:{OPCUA_PORT}/"
USER, PASSWORD = "mes", "bench-pw"
PUBLISH_MS = 10
BASELINE_S = float(os.environ.get("BASELINE_S", "40"))
logging.getLogger("asyncua").setLevel(logging.CRITICAL)
binary = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "target/release/treadgauge")
pieces_wanted = int(sys.argv[2]) if len(sys.argv) > 2 else 100
clients_wanted = int(sys.argv[3]) if len(sys.argv) > 3 else 10
hold_s = float(sys.argv[4]) if len(sys.argv) > 4 else 60.0
TICK = os.sysconf("SC_CLK_TCK")


def start_daemon(tmp):
    users = os.path.join(tmp, "opcua-users")
    with open(users, "w") as f:
        f.write(f"{USER}:{PASSWORD}\n")
    config = os.path.join(tmp, "treadgauge.toml")
    with open(config, "w") as f:
        f.write(f'recipe = "{ROOT}/config/recipe-aliquot.toml"\n'
                f'[replay]\nrecording = "{ROOT}/tests/data/demo"\npace = "recorded"\nloop = true\n'
                f'[measure.disparity]\nbaseline_mm = 75.0\nsubpixel_steps = 8\n'
                f'[plc]\nbind = "127.0.0.1:{MODBUS_PORT}"\nbuffered = false\n'
                f'[opcua]\nbind = "127.0.0.1:{OPCUA_PORT}"\nsecurity_none = true\n'
                f'users_file = "{users}"\npki_dir = "{tmp}/pki"\n')
    log = open(os.path.join(tmp, "daemon.log"), "w+")
    return subprocess.Popen([binary, "run", "--config", config], stderr=log), log


def cpu_s(pid):
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK  # utime, stime


def rss_mib(pid):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) / 1024
    return float("nan")


class Poller(threading.Thread):
    """Reads IR 104-138 every 5 ms; records when each new seq was first seen, and its latency_ms."""

    def __init__(self):
        super().__init__(daemon=True)
        self.first_seen = {}  # seq -> monotonic time
        self.latency = {}  # seq -> IR 138
        self.stop = False

    def run(self):
        c = ModbusTcpClient("127.0.0.1", port=MODBUS_PORT, timeout=3)
        c.connect()
        last = None
        next_at = time.monotonic()
        while not self.stop:
            r = c.read_input_registers(104, count=35)
            now = time.monotonic()
            if not r.isError():
                seq = r.registers[0]
                if seq != last and seq != 0:
                    self.first_seen.setdefault(seq, now)
                    self.latency.setdefault(seq, r.registers[34])
                    last = seq
            next_at += 0.005
            time.sleep(max(0.0, next_at - time.monotonic()))
        c.close()


class Handler:
    def __init__(self):
        self.data = {}  # seq -> monotonic time of the data change
        self.events = {}  # seq -> monotonic time of the event

    def datachange_notification(self, node, value, data):
        if value:
            self.data.setdefault(value, time.monotonic())

    def event_notification(self, event):
        self.events.setdefault(event.Seq, time.monotonic())


async def subscribe(handler):
    client = Client(URL, timeout=5)
    client.set_user(USER)
    client.set_password(PASSWORD)
    await client.connect()
    idx = await client.get_namespace_index("urn:treadgauge")
    seq = await client.nodes.objects.get_child([f"{idx}:Treadgauge", f"{idx}:LastResult", f"{idx}:Seq"])
    params = ua.CreateSubscriptionParameters(RequestedPublishingInterval=PUBLISH_MS,
                                             RequestedLifetimeCount=10000,
                                             RequestedMaxKeepAliveCount=3000)
    sub = await client.create_subscription(params, handler)
    revised = sub.parameters.RequestedPublishingInterval
    await sub.subscribe_data_change(seq, sampling_interval=0)
    event_type = client.get_node(ua.NodeId("ResultEventType", idx))
    flt = await get_filter_from_event_type([event_type])
    of_type = ua.ContentFilterElement(FilterOperator=ua.FilterOperator.OfType,
                                      FilterOperands=[ua.LiteralOperand(Value=ua.Variant(event_type.nodeid))])
    flt.WhereClause = ua.ContentFilter(Elements=[of_type])
    await sub.subscribe_events(client.nodes.server, event_type, evfilter=flt)
    return client, revised


def pct(values, p):
    values = sorted(values)
    return values[min(len(values) - 1, int(round(p / 100 * (len(values) - 1))))]


def row(label, values):
    if not values:
        return f"| {label} | 0 | – | – | – |"
    return (f"| {label} | {len(values)} | {pct(values, 50):.1f} | {pct(values, 99):.1f} | "
            f"{max(values):.1f} |")


async def window(pid, poller, seconds=None, pieces=None, handler=None):
    """CPU seconds per second and the seqs first seen over Modbus during the window."""
    start_seqs = set(poller.first_seen)
    c0, t0 = cpu_s(pid), time.monotonic()
    while True:
        await asyncio.sleep(0.5)
        new = [s for s in poller.first_seen if s not in start_seqs]
        if seconds is not None and time.monotonic() - t0 >= seconds:
            break
        if pieces is not None and len(new) >= pieces + 2:
            break
    c1, t1 = cpu_s(pid), time.monotonic()
    await asyncio.sleep(0.5)  # the last pieces' notifications
    return (c1 - c0) / (t1 - t0), new, t1 - t0


async def bench(pid):
    for _ in range(100):
        try:
            socket.create_connection(("127.0.0.1", OPCUA_PORT), timeout=1).close()
            break
        except OSError:
            await asyncio.sleep(0.2)
    poller = Poller()
    poller.start()
    await asyncio.sleep(3)  # warm up: the first pieces, the first reads
    print(f"load before: {os.getloadavg()}")

    cpu0, seqs0, dt0 = await window(pid, poller, seconds=BASELINE_S)
    lat0 = [poller.latency[s] for s in seqs0]

    handler = Handler()
    client, revised = await subscribe(handler)
    print(f"publishing interval asked {PUBLISH_MS} ms, revised to {revised} ms")
    await asyncio.sleep(1)
    cpu1, seqs1, dt1 = await window(pid, poller, pieces=pieces_wanted, handler=handler)
    lat1 = [poller.latency[s] for s in seqs1]
    # The first and last seq of the window may straddle its edges; the rest are whole.
    measured = seqs1[1:-1]
    to_data = [(handler.data[s] - poller.first_seen[s]) * 1000 for s in measured if s in handler.data]
    to_event = [(handler.events[s] - poller.first_seen[s]) * 1000 for s in measured if s in handler.events]
    missed_data = [s for s in measured if s not in handler.data]
    missed_events = [s for s in measured if s not in handler.events]
    await client.disconnect()

    print(f"\nload during: {os.getloadavg()}")
    print("\n(a) Modbus IR 104 first seen (200 Hz poll) to the same seq over OPC UA, ms")
    print("| path | pieces | p50 | p99 | max |\n|---|---|---|---|---|")
    print(row("LastResult.Seq data change", to_data))
    print(row("ResultEvent", to_event))
    print(f"missed: data change {len(missed_data)}, events {len(missed_events)} of {len(measured)}")
    print("\n(b) Modbus verdict latency (IR 138, ms) and the daemon's CPU")
    print("| OPC UA client | window s | pieces | latency p50 | p99 | max | CPU (cores) |\n|---|---|---|---|---|---|---|")
    for label, lat, cpu, dt in [("none", lat0, cpu0, dt0), ("1 subscribed", lat1, cpu1, dt1)]:
        if lat:
            print(f"| {label} | {dt:.0f} | {len(lat)} | {pct(lat, 50)} | {pct(lat, 99)} | {max(lat)} | {cpu:.3f} |")

    rss0 = rss_mib(pid)
    clients = []
    for _ in range(clients_wanted):
        clients.append((await subscribe(Handler()))[0])
    rss_peak = rss_mib(pid)
    t0 = time.monotonic()
    while time.monotonic() - t0 < hold_s:
        await asyncio.sleep(1)
        rss_peak = max(rss_peak, rss_mib(pid))
    rss1 = rss_mib(pid)
    for c in clients:
        await c.disconnect()
    await asyncio.sleep(2)
    rss2 = rss_mib(pid)
    print(f"\n(c) VmRSS, MiB, {clients_wanted} clients subscribed (data change + events) for {hold_s:.0f} s")
    print("| before | peak | after the hold | 2 s after they left | increase |\n|---|---|---|---|---|")
    print(f"| {rss0:.1f} | {rss_peak:.1f} | {rss1:.1f} | {rss2:.1f} | {rss1 - rss0:.1f} |")
    poller.stop = True
    print(f"\nload after: {os.getloadavg()}")


def main():
    with tempfile.TemporaryDirectory() as tmp:
        daemon, log = start_daemon(tmp)
        try:
            asyncio.run(bench(daemon.pid))
        finally:
            daemon.send_signal(signal.SIGTERM)
            try:
                daemon.wait(timeout=20)
            except subprocess.TimeoutExpired:
                daemon.kill()
            log.seek(0)
            text = log.read()
            if "panicked" in text or "ERROR" in text:
                print(text[-2000:])


if __name__ == "__main__":
    main()
