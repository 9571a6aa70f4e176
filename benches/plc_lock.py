#!/usr/bin/env python3
"""PLC read latency while a second client writes HR 2 (control) in a loop (issue 26, finding 5).

Every control write that changes the state is journaled with an fsync; before the fix the line's
lock was held across it, so every PLC read waited. This probe reads the result block
(IR 100-139, FC04) every 20 ms as a PLC scan does, first quiet, then while a second connection
writes HR 2 at RATE Hz, toggling b0 (buffered mode) with b1 (measuring) kept on, so every write
is a change the store records. Prints p50 / p99 / max of the reads in ms for both phases and the
writes achieved. A measurement, not a test: run it against a daemon with a [store].

WRITERS connections share RATE (each writes RATE/WRITERS Hz): one connection waits for each
write to be durable before the next (a disk's fsync bounds it), several let the journal take
their writes in one commit. TOGGLE=0 writes the same value every time, as a PLC rewriting its
control word each scan does (no change: nothing to journal).

usage: plc_lock.py MODBUS_PORT [QUIET_S=5] [LOAD_S=20] [RATE=250] [WRITERS=1] [TOGGLE=1]
"""
import asyncio
import sys
import time

from pymodbus.client import AsyncModbusTcpClient

port = int(sys.argv[1])
quiet_s = float(sys.argv[2]) if len(sys.argv) > 2 else 5.0
load_s = float(sys.argv[3]) if len(sys.argv) > 3 else 20.0
rate = float(sys.argv[4]) if len(sys.argv) > 4 else 250.0
writers = int(sys.argv[5]) if len(sys.argv) > 5 else 1
toggle = (sys.argv[6] != "0") if len(sys.argv) > 6 else True


async def reader(stop, lat):
    c = AsyncModbusTcpClient("127.0.0.1", port=port)
    await c.connect()
    while time.monotonic() < stop:
        t = time.perf_counter()
        try:
            await c.read_input_registers(100, count=40)
            lat.append((time.perf_counter() - t) * 1000)
        except Exception:
            lat.append(float("inf"))
        await asyncio.sleep(0.02)
    c.close()


async def writer(stop, wlat):
    c = AsyncModbusTcpClient("127.0.0.1", port=port)
    await c.connect()
    period = writers / rate
    nxt = time.monotonic()
    value = 0b11
    while time.monotonic() < stop:
        if toggle:
            value ^= 0b01
        t = time.perf_counter()
        await c.write_register(2, value)
        wlat.append((time.perf_counter() - t) * 1000)
        nxt += period
        delay = nxt - time.monotonic()
        if delay > 0:
            await asyncio.sleep(delay)
        else:
            nxt = time.monotonic()
    await c.write_register(2, 0b11)
    c.close()


def pct(v, q):
    v = sorted(v)
    return v[min(len(v) - 1, int(q * len(v)))]


def show(name, v, secs):
    print(f"{name}: n={len(v)} ({len(v) / secs:.0f}/s) p50={pct(v, .5):.2f} "
          f"p99={pct(v, .99):.2f} max={max(v):.2f} ms")


async def main():
    quiet = []
    await reader(time.monotonic() + quiet_s, quiet)
    stop = time.monotonic() + load_s
    loaded, writes = [], []
    await asyncio.gather(reader(stop, loaded), *[writer(stop, writes) for _ in range(writers)])
    show("plc reads, quiet", quiet, quiet_s)
    what = "toggled" if toggle else "unchanged"
    show(f"plc reads, HR 2 written ({what}) at {rate:.0f} Hz by {writers}", loaded, load_s)
    show("HR 2 writes (to durable)", writes, load_s)


asyncio.run(main())
