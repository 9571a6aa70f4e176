#!/usr/bin/env python3
"""The status page flooded while a PLC polls (issue 26, finding 1): PLC read latency, the
answers by status, and the daemon's resident size and descriptors before, during and after.

CLIENTS keep-alive connections ask as fast as they can for SECONDS, cycling through the page,
the JSON API, /metrics and both pictures (the page's rate limit answers most of them 429);
meanwhile one Modbus connection reads the result block (IR 100-139, FC04) every 20 ms as a PLC
scan does, in a process of its own (in the flooding event loop its reads would wait for the
flood's coroutines, not for the daemon). Before the flood: the resident size cold, then after one request of every path
(the first report picture and chart load the font and the drawing code once), then 3 s of
quiet PLC reads. The figures: PLC read p50 / p99 / max quiet and under the flood, requests
answered by status, resident size (VmRSS, MiB) cold, warm, peak and 2 s after, and the growth
from warm. A measurement, not a test: run it against a daemon with [http] (the demo has it).

usage: http_flood.py PID HTTP_PORT MODBUS_PORT [CLIENTS=64] [SECONDS=20] [PATHS]

PATHS (comma-separated, e.g. `/last.png,/chart/length.png`) floods only those paths, to see
what a part of the page costs; the warm-up still asks for every path once.
"""
import asyncio
import collections
import multiprocessing
import os
import sys
import time

from pymodbus.client import AsyncModbusTcpClient

pid, http_port, modbus_port = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
clients = int(sys.argv[4]) if len(sys.argv) > 4 else 64
seconds = float(sys.argv[5]) if len(sys.argv) > 5 else 20.0
PATHS = ["/", "/api/status", "/api/results?limit=100", "/metrics", "/last.png",
         "/chart/length.png"]
FLOODED = sys.argv[6].split(",") if len(sys.argv) > 6 else PATHS


def rss_mib():
    with open(f"/proc/{pid}/status") as status:
        for line in status:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) / 1024
    return float("nan")


def descriptors():
    return len(os.listdir(f"/proc/{pid}/fd"))


async def get(reader, writer, path):
    """One keep-alive GET; its status (the body read and dropped)."""
    writer.write(f"GET {path} HTTP/1.1\r\nHost: x\r\n\r\n".encode())
    await writer.drain()
    line = await reader.readline()
    if not line:
        return None
    code = int(line.split()[1])
    length = 0
    while True:
        header = await reader.readline()
        if header in (b"\r\n", b""):
            break
        if header.lower().startswith(b"content-length:"):
            length = int(header.split(b":")[1])
    if length:
        await reader.readexactly(length)
    return code


async def client(stop, answers):
    n = 0
    while time.monotonic() < stop:
        try:
            reader, writer = await asyncio.open_connection("127.0.0.1", http_port)
            while time.monotonic() < stop:
                code = await get(reader, writer, FLOODED[n % len(FLOODED)])
                n += 1
                if code is None:
                    break
                answers[code] += 1
            writer.close()
        except Exception as err:  # a refused or closed connection: counted, tried again
            answers[type(err).__name__] += 1
            await asyncio.sleep(0.05)


async def plc(stop, latencies):
    modbus = AsyncModbusTcpClient("127.0.0.1", port=modbus_port)
    await modbus.connect()
    while time.monotonic() < stop:
        started = time.perf_counter()
        try:
            await modbus.read_input_registers(100, count=40)
            latencies.append((time.perf_counter() - started) * 1000)
        except Exception:
            latencies.append(float("inf"))
        await asyncio.sleep(0.02)
    modbus.close()


def plc_process(stop, out):
    """The PLC's reads in a process of its own; the latencies put on `out`."""
    latencies = []
    asyncio.run(plc(stop, latencies))
    out.put(latencies)


def plc_apart(stop):
    """Starts the PLC process polling until `stop` (time.monotonic, shared across processes
    on Linux); joined by `.get()` on the returned queue."""
    out = multiprocessing.Queue()
    multiprocessing.Process(target=plc_process, args=(stop, out), daemon=True).start()
    return out


def pct(values, q):
    values = sorted(values)
    return values[min(len(values) - 1, int(q * len(values)))]


def said(name, values):
    return (f"{name}: n={len(values)} p50={pct(values, .5):.2f} p99={pct(values, .99):.2f} "
            f"max={max(values):.2f} ms")


async def main():
    cold, cold_fds = rss_mib(), descriptors()
    reader, writer = await asyncio.open_connection("127.0.0.1", http_port)
    for path in PATHS:
        await get(reader, writer, path)
    writer.close()
    await asyncio.sleep(1)
    warm = rss_mib()
    quiet = plc_apart(time.monotonic() + 3)
    await asyncio.sleep(3.5)
    quiet = quiet.get()
    stop = time.monotonic() + seconds
    answers = collections.Counter()
    flooded = plc_apart(stop)
    peak = [warm]

    async def watch():
        while time.monotonic() < stop:
            peak[0] = max(peak[0], rss_mib())
            await asyncio.sleep(0.2)

    await asyncio.gather(watch(), *[client(stop, answers) for _ in range(clients)])
    flooded = flooded.get()
    await asyncio.sleep(2)
    after = rss_mib()
    statuses = {k: v for k, v in answers.items() if isinstance(k, int)}
    print(f"clients {clients}, {seconds:.0f} s: {sum(statuses.values())} answered, "
          f"by status {dict(sorted(statuses.items()))}, errors "
          f"{ {k: v for k, v in answers.items() if not isinstance(k, int)} }")
    print(said("PLC reads quiet", quiet))
    print(said("PLC reads flood", flooded))
    print(f"RSS MiB: cold {cold:.1f}, warm {warm:.1f}, peak {peak[0]:.1f}, after {after:.1f}; "
          f"growth from warm: peak {peak[0] - warm:+.1f}, after {after - warm:+.1f}")
    print(f"descriptors: before {cold_fds}, after {descriptors()}")


asyncio.run(main())
