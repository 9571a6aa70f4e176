#!/usr/bin/env python3
"""Drives the daemon's OPC UA server with a client no one here wrote (Python asyncua), beside a
Modbus client (pymodbus) on the same daemon, then stops it with SIGTERM. Run by .ci/run:

    python3 tests/opcua_client.py target/release/treadgauge

Prints one line per check and a closing 'N passed, M failed'; exits non-zero on any failure.
"""
import asyncio
import logging
import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time

from asyncua import Client, ua
from asyncua.common.events import get_filter_from_event_type
from asyncua.crypto.cert_gen import setup_self_signed_certificate
from asyncua.crypto.security_policies import SecurityPolicyBasic256Sha256
from cryptography.x509.oid import ExtendedKeyUsageOID
from pymodbus.client import ModbusTcpClient

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OPCUA_PORT = 14840
MODBUS_PORT = 15040
URL = f"opc.tcp://127.0.0.1:{OPCUA_PORT}/"
NAMESPACE = "urn:treadgauge"
USER, PASSWORD = "mes", "tread-gauge-pw"
results = {"passed": 0, "failed": 0}
logging.getLogger("asyncua").setLevel(logging.CRITICAL)


def check(name, ok, detail=""):
    results["passed" if ok else "failed"] += 1
    print(("ok   " if ok else "FAIL ") + name + (f": {detail}" if detail and not ok else ""))
    sys.stdout.flush()


def start_daemon(binary, tmp):
    users = os.path.join(tmp, "opcua-users")
    with open(users, "w") as f:
        f.write(f"# user:password\n{USER}:{PASSWORD}\n")
    config = os.path.join(tmp, "treadgauge.toml")
    with open(config, "w") as f:
        f.write(f'recipe = "{ROOT}/config/recipe-aliquot.toml"\n'
                f'[replay]\nrecording = "{ROOT}/tests/data/demo"\npace = "recorded"\nloop = true\n'
                f'[measure.disparity]\nbaseline_mm = 75.0\nsubpixel_steps = 8\n'
                f'[plc]\nbind = "127.0.0.1:{MODBUS_PORT}"\nfifo_depth = 64\n'
                f'[opcua]\nbind = "127.0.0.1:{OPCUA_PORT}"\nsecurity_none = true\n'
                f'users_file = "{users}"\npki_dir = "{tmp}/pki"\n')
    log = open(os.path.join(tmp, "daemon.log"), "w+")
    return subprocess.Popen([binary, "run", "--config", config], stderr=log), log


def modbus():
    c = ModbusTcpClient("127.0.0.1", port=MODBUS_PORT, timeout=3)
    assert c.connect(), "cannot connect to Modbus"
    return c


def modbus_result(c):
    """(seq, piece_no, length µm, width µm) shown over Modbus, read in one request."""
    r = c.read_input_registers(100, count=40).registers
    i32 = lambda hi, lo: ((hi << 16) | lo) - ((1 << 32) if hi & 0x8000 else 0)
    return r[4], (r[5] << 16) | r[6], i32(r[12], r[13]), i32(r[14], r[15])


async def connect(user=USER, password=PASSWORD):
    client = Client(URL, timeout=5)
    if user is not None:
        client.set_user(user)
        client.set_password(password)
    await client.connect()
    return client


async def wait_until(predicate, timeout=5.0, every=0.05):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if await predicate():
            return True
        await asyncio.sleep(every)
    return False


class Events:
    def __init__(self):
        self.seen = []

    def event_notification(self, event):
        self.seen.append(event)


async def run_checks(tmp):
    for _ in range(100):
        try:
            socket.create_connection(("127.0.0.1", OPCUA_PORT), timeout=1).close()
            break
        except OSError:
            await asyncio.sleep(0.2)

    client = await connect()
    try:
        idx = await client.get_namespace_index(NAMESPACE)
        tg = await client.nodes.objects.get_child([f"{idx}:Treadgauge"])
        children = {(await n.read_browse_name()).Name for n in await tg.get_children()}
        check("browse: Treadgauge holds Device, Recipe, LastResult, Results",
              {"Device", "Recipe", "LastResult", "Results"} <= children, str(children))
        last = await tg.get_child([f"{idx}:LastResult"])
        types = {}
        for name in ["Seq", "PieceNo", "Time", "Valid", "Pass", "LengthMm", "WidthMm", "ThicknessMm"]:
            node = await last.get_child([f"{idx}:{name}"])
            types[name] = await node.read_data_type_as_variant_type()
        check("LastResult variables have the documented types",
              types["Seq"] == ua.VariantType.UInt16 and types["LengthMm"] == ua.VariantType.Double
              and types["Valid"] == ua.VariantType.Boolean and types["Time"] == ua.VariantType.DateTime,
              str(types))

        # Every piece once and in order, as events on the Server object.
        events = Events()
        sub = await client.create_subscription(20, events)
        event_type = client.get_node(ua.NodeId("ResultEventType", idx))
        await sub.subscribe_events(client.nodes.server, event_type, evfilter=await result_event_filter(event_type))
        received = await wait_until(lambda: asyncio.sleep(0, len(events.seen) >= 4), timeout=30)
        pieces = [e.PieceNo for e in events.seen]
        check("events: at least 4 pieces raised while subscribed", received, str(pieces))
        check("events: every piece once and in order (piece_no +1 each)",
              all(b == a + 1 for a, b in zip(pieces, pieces[1:])), str(pieces))
        first = events.seen[0] if events.seen else None
        check("events carry the result (Seq, LengthMm, Valid)",
              first is not None and isinstance(first.LengthMm, float) and first.Seq > 0
              and first.Valid in (True, False), str(vars(first)) if first else "no event")
        await sub.delete()

        # The same result over both transports (buffered mode: the head stays until acknowledged).
        mb = modbus()
        seq_node = await last.get_child([f"{idx}:Seq"])
        length_node = await last.get_child([f"{idx}:LengthMm"])
        piece_node = await last.get_child([f"{idx}:PieceNo"])
        await asyncio.sleep(0.2)
        m_seq, m_piece, m_length, _ = modbus_result(mb)
        o_seq = await seq_node.read_value()
        o_piece = await piece_node.read_value()
        o_length = await length_node.read_value()
        check("Modbus and OPC UA show the same result",
              m_seq == o_seq and m_piece == o_piece and m_seq > 0
              and o_length is not None and round(o_length * 1000) == m_length,
              f"modbus {(m_seq, m_piece, m_length)} opcua {(o_seq, o_piece, o_length)}")

        # Acknowledge over OPC UA: Modbus moves on; and over Modbus: OPC UA moves on.
        results_node = await tg.get_child([f"{idx}:Results"])
        removed = await results_node.call_method(f"{idx}:Acknowledge", ua.Variant(o_seq, ua.VariantType.UInt16))
        check("Acknowledge(seq) over OPC UA removes the head", removed is True, str(removed))
        moved = await wait_until(lambda: asyncio.sleep(0, modbus_result(mb)[0] != o_seq), timeout=2)
        check("... and Modbus shows the next result at once", moved, str(modbus_result(mb)))
        head = modbus_result(mb)[0]
        mb.write_register(0, head)
        moved = await wait_until(lambda: _differs(seq_node, head), timeout=2)
        check("an acknowledge over Modbus reaches OPC UA within 2 s", moved)
        wrong = await results_node.call_method(f"{idx}:Acknowledge", ua.Variant(60000, ua.VariantType.UInt16))
        check("a wrong seq removes nothing (the FIFO's rule)", wrong is False, str(wrong))

        # A recipe selected over OPC UA becomes the one in force for Modbus too.
        recipe = await tg.get_child([f"{idx}:Recipe"])
        args = [ua.Variant(42, ua.VariantType.UInt16), ua.Variant("opcua test", ua.VariantType.String)]
        for nominal, grade in [(150.2, 2), (37.0, 2), (26.0, 3)]:
            args += [ua.Variant(nominal, ua.VariantType.Double), ua.Variant(grade, ua.VariantType.Byte)]
        status = await recipe.call_method(f"{idx}:Select", *args)
        check("Recipe.Select is accepted", status in ("applied", "pending"), str(status))
        applied = await wait_until(lambda: asyncio.sleep(0, mb.read_input_registers(4, count=1).registers[0] == 42), timeout=5)
        check("... and Modbus IR 4 reads the new recipe id", applied)
        id_node = await recipe.get_child([f"{idx}:Id"])
        check("... and Recipe.Id reads it over OPC UA", await wait_until(lambda: _equals(id_node, 42)))
        bad = args[:2] + [ua.Variant(-5.0, ua.VariantType.Double)] + args[3:]
        status = await recipe.call_method(f"{idx}:Select", *bad)
        check("an invalid recipe is rejected as over Modbus", status == "rejected", str(status))

        # Measuring off and on: HR 2 b1 over Modbus reads the same.
        device = await tg.get_child([f"{idx}:Device"])
        await device.call_method(f"{idx}:SetMeasuring", ua.Variant(False, ua.VariantType.Boolean))
        off = mb.read_holding_registers(2, count=1).registers[0]
        measuring = await device.get_child([f"{idx}:Measuring"])
        check("SetMeasuring(false): HR 2 b1 clears, Device.Measuring false",
              off & 0b10 == 0 and await wait_until(lambda: _equals(measuring, False)), f"HR2={off}")
        await device.call_method(f"{idx}:SetMeasuring", ua.Variant(True, ua.VariantType.Boolean))
        check("SetMeasuring(true): HR 2 b1 set", mb.read_holding_registers(2, count=1).registers[0] & 0b10 != 0)
        try:
            await results_node.call_method(f"{idx}:Acknowledge", ua.Variant("x", ua.VariantType.String))
            check("a mistyped argument is refused", False, "accepted")
        except ua.UaStatusCodeError as err:
            check("a mistyped argument is refused", "BadTypeMismatch" in type(err).__name__ or "TypeMismatch" in str(err), str(err))
        mb.close()
    finally:
        await client.disconnect()

    for label, user, password in [("a bad password", USER, "wrong"), ("an unknown user", "eve", PASSWORD),
                                  ("an anonymous session", None, None)]:
        try:
            c = await connect(user, password)
            await c.disconnect()
            check(f"{label} is refused", False, "session opened")
        except Exception as err:  # noqa: BLE001 - any refusal counts; a session does not
            check(f"{label} is refused", True, str(err))

    await secure_checks(tmp)
    await fuzz_checks()


async def result_event_filter(event_type):
    """asyncua's filter for the type, with the where clause as OfType: async-opcua compares no
    NodeIds in InList, which asyncua writes by default (docs/opcua.md)."""
    flt = await get_filter_from_event_type([event_type])
    of_type = ua.ContentFilterElement()
    of_type.FilterOperator = ua.FilterOperator.OfType
    of_type.FilterOperands = [ua.LiteralOperand(Value=ua.Variant(event_type.nodeid))]
    flt.WhereClause = ua.ContentFilter(Elements=[of_type])
    return flt


async def _differs(node, value):
    return await node.read_value() != value


async def _equals(node, value):
    return await node.read_value() == value


async def secure_checks(tmp):
    """Basic256Sha256 SignAndEncrypt with a client certificate the server does not trust yet."""
    key, cert = os.path.join(tmp, "client-key.pem"), os.path.join(tmp, "client-cert.der")
    app_uri = "urn:treadgauge:test-client"
    await setup_self_signed_certificate(
        key_file=__import__("pathlib").Path(key), cert_file=__import__("pathlib").Path(cert),
        app_uri=app_uri, host_name="localhost", cert_use=[ExtendedKeyUsageOID.CLIENT_AUTH],
        subject_attrs={"countryName": "DE", "stateOrProvinceName": "NRW", "localityName": "Line",
                       "organizationName": "treadgauge tests"})

    async def secure_client():
        c = Client(URL, timeout=5)
        c.application_uri = app_uri
        c.set_user(USER)
        c.set_password(PASSWORD)
        await c.set_security(SecurityPolicyBasic256Sha256, certificate=cert, private_key=key,
                             mode=ua.MessageSecurityMode.SignAndEncrypt)
        await c.connect()
        return c

    try:
        c = await secure_client()
        await c.disconnect()
        check("an untrusted client certificate is refused", False, "session opened")
    except Exception as err:  # noqa: BLE001
        check("an untrusted client certificate is refused", True, str(err))
    rejected = os.path.join(tmp, "pki", "rejected")
    trusted = os.path.join(tmp, "pki", "trusted")
    names = os.listdir(rejected) if os.path.isdir(rejected) else []
    check("... and kept in pki/rejected for the administrator", len(names) == 1, str(names))
    os.makedirs(trusted, exist_ok=True)
    for name in names:
        shutil.move(os.path.join(rejected, name), os.path.join(trusted, name))
    try:
        c = await secure_client()
        idx = await c.get_namespace_index(NAMESPACE)
        seq = await c.nodes.objects.get_child([f"{idx}:Treadgauge", f"{idx}:LastResult", f"{idx}:Seq"])
        value = await seq.read_value()
        await c.disconnect()
        check("once trusted, Basic256Sha256 SignAndEncrypt reads LastResult.Seq", isinstance(value, int), str(value))
    except Exception as err:  # noqa: BLE001
        check("once trusted, Basic256Sha256 SignAndEncrypt reads LastResult.Seq", False, repr(err))


async def fuzz_checks():
    """10 000 malformed messages, seeded, on as many connections as the server leaves open: the server answers or closes, never
    falls over, and Modbus and OPC UA serve afterwards."""
    rng = random.Random(31)
    hello = b"HELF"
    sent = connections = 0
    while sent < 10_000 and connections < 2_000:
        connections += 1
        try:
            s = socket.create_connection(("127.0.0.1", OPCUA_PORT), timeout=2)
        except OSError as err:
            check("fuzz: connections accepted", False, str(err))
            return
        s.settimeout(0.2)
        try:
            for _ in range(100):
                kind = rng.randrange(4)
                if kind == 0:
                    body = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 64)))
                elif kind == 1:  # a header claiming a huge message
                    body = hello + (0xFFFFFFF0).to_bytes(4, "little") + bytes(8)
                elif kind == 2:  # a HELLO with a short or garbled body
                    body = hello + (8 + rng.randrange(40)).to_bytes(4, "little") + bytes(rng.randrange(256) for _ in range(rng.randrange(40)))
                else:  # a MSG/OPN chunk on a channel never opened
                    body = rng.choice([b"MSGF", b"OPNF", b"CLOF", b"ERRF"]) + (24).to_bytes(4, "little") + bytes(rng.randrange(256) for _ in range(16))
                s.sendall(body)
                sent += 1
        except OSError:
            pass  # the server closed the connection: what it should do with garbage
        finally:
            s.close()
    check(f"fuzz: {sent} malformed messages sent on {connections} connections", sent >= 10_000, str(sent))
    try:
        c = await connect()
        idx = await c.get_namespace_index(NAMESPACE)
        seq = await c.nodes.objects.get_child([f"{idx}:Treadgauge", f"{idx}:LastResult", f"{idx}:Seq"])
        await seq.read_value()
        await c.disconnect()
        check("fuzz: OPC UA still serves", True)
    except Exception as err:  # noqa: BLE001
        check("fuzz: OPC UA still serves", False, repr(err))
    mb = modbus()
    check("fuzz: Modbus still serves", not mb.read_input_registers(0, count=1).isError())
    mb.close()


def main():
    binary = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "target/release/treadgauge")
    with tempfile.TemporaryDirectory() as tmp:
        daemon, log = start_daemon(binary, tmp)
        try:
            asyncio.run(asyncio.wait_for(run_checks(tmp), timeout=240))
        except Exception as err:  # noqa: BLE001
            check("the checks ran to the end", False, repr(err))
        finally:
            if daemon.poll() is None:
                daemon.send_signal(signal.SIGTERM)
                try:
                    code = daemon.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    daemon.kill()
                    code = None
                check("SIGTERM: clean exit", code == 0, f"exit {code}")
            else:
                check("the daemon ran throughout", False, f"exited {daemon.returncode}")
            log.seek(0)
            text = log.read()
            check("daemon log: no panic", "panicked" not in text, text[-2000:])
            check("daemon log: warns of the unsecured endpoint", "without signing or encryption" in text, text[-2000:])
            check("daemon log: no password", PASSWORD not in text)
    print(f"{results['passed']} passed, {results['failed']} failed")
    return 1 if results["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
