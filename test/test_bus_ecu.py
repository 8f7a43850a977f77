"""The ECU simulator as a real process behind a host-local bus, driven by an in-test VCU (no ROS).

The VCU here is the batch runner's own controller chain (driver, pedal map, steering,
controllers of ``flywheel_hybrid.model.sim.Loop``) on a python-can bus, so the lockstep run over
the bus must equal ``run(p, cycle, interface=Codec())`` to the bit.  The ECU tests run on both
host-local buses: ``remote`` (a client of the ECU's loopback hub) and ``udp_multicast`` (an
interface-local IPv6 group).
"""
import json
import os
import random
import subprocess
import sys
import threading
import time

import can
import pytest

from flywheel_hybrid.bus import buslog
from flywheel_hybrid.bus.codec import Codec
from flywheel_hybrid.bus.link import Link
from flywheel_hybrid.bus.transport import BusConfigError, BusPort, multicast_group, open_port
from flywheel_hybrid.model.controllers import safe_command
from flywheel_hybrid.model.cycles import load_cycle
from flywheel_hybrid.model.plant import Driveline
from flywheel_hybrid.model.sim import Loop, run
from flywheel_hybrid.params import load_params
from ports import loopback_port

SHORT = "t_s,v_mps\n0,0\n2,0\n6,4.2\n9,4.2\n13,8\n16,8\n19,0\n22,0\n"
BASE = int(os.environ.get("FLYWHEEL_TEST_DOMAIN_BASE", "60")) + 30     # domains BASE + 1.. of its own
CODEC = Codec()


def port_for(k):
    """Loopback port of a test's bus, in the suite's own block."""
    return loopback_port(30, k)


BUSES = ("remote", "udp_multicast")


def channel_for(interface, k):
    """A test's own host-local bus channel (``udp_multicast``: the group ff01::4649:<port>, apart
    from the graph runs' ff01::4648:<domain>)."""
    port = port_for(k if interface == "remote" else k + 5)
    return f"ws://127.0.0.1:{port}/" if interface == "remote" else f"[ff01::4649:{port:x}]:{port}"


@pytest.fixture
def short_cycle(tmp_path):
    path = tmp_path / "short.csv"
    path.write_text(SHORT)
    return str(path)


class Ecu:
    def __init__(self, tmp_path, interface, k, **params):
        self.interface, self.channel = interface, channel_for(interface, k)
        self.results = tmp_path / "ecu.json"
        self.log = tmp_path / "ecu_bus.blf"
        cmd = [sys.executable, "-m", "flywheel_hybrid.bus.ecu_sim", "--serve-bus", "--bus-log", str(self.log),
               "--results", str(self.results), "-p", f"bus_interface:={interface}",
               "-p", f"bus_channel:={self.channel}"]
        for k, v in params.items():
            cmd += ["-p", f"{k}:={v}"]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     stdin=subprocess.DEVNULL)

    def wait_results(self, timeout_s):
        t0 = time.monotonic()
        while not self.results.exists() and time.monotonic() - t0 < timeout_s and self.proc.poll() is None:
            time.sleep(0.05)
        time.sleep(0.2)
        return json.loads(self.results.read_text()) if self.results.exists() else None

    def stop(self):
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            out, err = self.proc.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, err = self.proc.communicate(timeout=5)
        return self.proc.returncode, err


def vcu(p, ecu, answer_until=None, max_age_s=5.0, inject=None):
    """The controller chain on the bus: answers each measurement set; returns (link, ticks answered).

    ``inject(k, cmd, port)``, when given, runs just before the genuine command set of tick k is sent."""
    loop = Loop(p, load_cycle(p.cycle))
    link = Link(open_port(ecu.interface, ecu.channel, 500000), CODEC.command, CODEC.measurement, 3, max_age_s,
                CODEC.results_id)
    dt = p.control_period_s
    answered = []
    deadline = time.monotonic() + 120.0
    while link.results is None and time.monotonic() < deadline:
        got = link.poll(0.1)
        if got is None:
            continue
        k, m = got
        link.rx.expect(k + 1, time.monotonic())
        ped = loop.driver.step(m.t_s, m.vehicle_speed_m_s)
        dem = loop.pedal_map.step(ped, m.vehicle_speed_m_s)
        sp = loop.steering.step(dem, m, dt)
        cmd = loop.controllers.step(sp, m, dt)
        if inject is not None:
            inject(k, cmd, link.port)
        if answer_until is None or k <= answer_until:
            link.send(k, cmd)
            answered.append(k)
    return link, answered


@pytest.mark.parametrize("interface", BUSES)
def test_lockstep_over_the_bus_equals_batch_through_the_codec(short_cycle, tmp_path, interface):
    p = load_params(overrides={"cycle": short_cycle, "flywheel_initial_speed_rad_s": 420.0})
    ecu = Ecu(tmp_path, interface, 1, cycle=short_cycle, flywheel_initial_speed_rad_s=420.0, lockstep="true")
    try:
        link, answered = vcu(p, ecu)
        doc = ecu.wait_results(30.0)
        link.close()
    finally:
        code, err = ecu.stop()
    assert code == 0, err
    assert link.results == doc                     # the results transfer over the bus is complete
    ref = run(p, load_cycle(short_cycle), history=False, interface=CODEC)
    assert doc["state"] == "done" and doc["ticks"] == 2200 and answered == list(range(2200))
    assert doc["results"]["fuel_g"] == ref["fuel_g"]
    assert doc["results"]["energy_kj"] == ref["energy_kj"]
    assert doc["results"] == json.loads(json.dumps(ref))
    assert doc["results"]["engine_starts"] >= 1
    b = doc["bus"]
    assert b["sets"] == 2200 and b["dropped_crc"] == b["dropped_counter"] == b["dropped_stale"] == 0
    assert b["frames_tx"] == 2200 * 5 and b["frames_rx"] == 2200 * 3      # counted before the results transfer
    s = link.stats
    assert s.sets == 2200 and s.frames_tx == 2200 * 3 and s.dropped_crc == s.dropped_counter == 0
    # the ECU's bus log holds every frame it sent and received
    frames = buslog.read(str(ecu.log))
    ids = [m.arbitration_id for m in frames]
    assert ids.count(0x200) == 2200 and ids.count(0x100) == 2200


class Attacker:
    """Every ``every``-th tick, ahead of the genuine command set: corrupted, replayed, skipped-ahead,
    delayed and garbage command frames, each kind counted as sent."""

    def __init__(self, every=50, garbage=20, seed=3):
        self.every, self.garbage = every, garbage
        self.rng = random.Random(seed)
        self.sent = {"crc": 0, "replayed": 0, "skipped": 0, "delayed": 0, "garbage": 0}
        self.ids = [m.frame_id for m in CODEC.command.messages] + [0x7FF, 0x0AB]

    def __call__(self, k, cmd, port):
        if k < 5 or k % self.every:
            return
        for fid, data in CODEC.command.encode(k, safe_command(2.0)):   # another command for tick k, a bit flipped
            bad = bytearray(data)
            bad[3] ^= 0x04
            port.send(fid, bytes(bad))
            self.sent["crc"] += 1
        for kind, tick in (("replayed", k - 1), ("delayed", k - 5), ("skipped", k + 2)):
            for fid, data in CODEC.command.encode(tick, safe_command(1.0)):
                port.send(fid, data)
                self.sent[kind] += 1
        for _ in range(self.garbage):
            port.send(self.rng.choice(self.ids), bytes(self.rng.randrange(256) for _ in range(8)))
            self.sent["garbage"] += 1


@pytest.mark.parametrize("interface", BUSES)
def test_faults_on_the_bus_are_dropped_counted_and_change_no_command(short_cycle, tmp_path, interface):
    """Corrupted CRC, replayed, skipped, delayed and garbage command frames on the real bus into a
    lockstep ECU: every one dropped and counted, and the run is still the batch run to the bit."""
    p = load_params(overrides={"cycle": short_cycle, "flywheel_initial_speed_rad_s": 420.0})
    ecu = Ecu(tmp_path, interface, 4, cycle=short_cycle, flywheel_initial_speed_rad_s=420.0, lockstep="true")
    attack = Attacker()
    try:
        link, answered = vcu(p, ecu, inject=attack)
        doc = ecu.wait_results(30.0)
        link.close()
    finally:
        code, err = ecu.stop()
    assert code == 0, err
    ref = run(p, load_cycle(short_cycle), history=False, interface=CODEC)
    assert doc["state"] == "done" and answered == list(range(2200))
    assert doc["results"] == json.loads(json.dumps(ref))            # no command changed by the faults
    assert doc["applied_commands"] == {"fresh": 2200, "late": 0, "safe": 0}
    b = doc["bus"]
    n_bad = sum(attack.sent.values())
    assert attack.sent["crc"] == 43 * 3 and n_bad == 43 * (4 * 3 + 20), attack.sent
    assert b["accepted"] == 2200 * 3 and b["sets"] == 2200                  # only the genuine frames taken
    assert b["dropped_crc"] + b["dropped_counter"] + b["dropped_stale"] + b["unknown_id"] == n_bad, b
    assert b["dropped_crc"] >= attack.sent["crc"]
    assert b["dropped_counter"] + b["dropped_stale"] >= attack.sent["replayed"] + attack.sent["skipped"] \
        + attack.sent["delayed"]
    assert b["frames_rx"] == 2200 * 3 + n_bad


@pytest.mark.parametrize("interface", BUSES)
def test_silent_bus_drives_the_ecu_safe_within_3_ticks(tmp_path, interface):
    cyc = tmp_path / "drive.csv"
    cyc.write_text("t_s,v_mps\n0,0\n0.5,0\n2,3\n4,3\n")
    p = load_params(overrides={"cycle": str(cyc), "driveline": "direct"})
    ecu = Ecu(tmp_path, interface, 2, cycle=str(cyc), driveline="direct", lockstep="false")
    try:
        link, answered = vcu(p, ecu, answer_until=150, max_age_s=0.008)
        doc = ecu.wait_results(30.0)
        link.close()
    finally:
        code, err = ecu.stop()
    assert code == 0, err
    t = doc["timing"]
    assert doc["state"] == "done" and doc["ticks"] == 400
    assert t["last_command_tick"] is not None and t["last_command_tick"] <= 156     # late by <= 50 ms
    ev = t["safe_events"][-1]                        # the silence at the end (start-up may have its own)
    assert ev["last_command_tick"] == t["last_command_tick"] and ev["until_tick"] == 399
    assert 1 <= ev["from_tick"] - ev["last_command_tick"] <= 3
    assert t["safe_command_ticks"] >= 400 - 151 - 3
    assert doc["bus"]["lost_events"] >= 1


def test_remote_bus_refuses_a_non_loopback_channel():
    for ch in ("ws://192.0.2.1:47000/", "ws://example.org:47000/", "ws://127.0.0.1/"):
        with pytest.raises(BusConfigError):
            open_port("remote", ch, 500000)


def test_multicast_bus_refuses_any_group_that_could_leave_the_machine():
    """Only an interface-local IPv6 group (ff01::/16) with a port: link-local and wider scopes,
    IPv4 groups, unicast addresses and malformed channels are refused."""
    for ch in ("[ff02::1]:47000", "[ff05::4648:1]:47000", "[ff0e::1]:47000", "[239.74.163.2]:47000",
               "239.74.163.2:47000", "[fe80::1]:47000", "[::1]:47000", "[ff01::1]", "ff01::1:47000",
               "[ff01::1]:0", "[ff01::1]:70000", "ws://127.0.0.1:47000/"):
        with pytest.raises(BusConfigError):
            multicast_group(ch)
    assert multicast_group("[ff01::4648:1]:46001") == ("ff01::4648:1", 46001)


def _ip6_counters() -> dict:
    with open("/proc/net/snmp6", encoding="ascii") as f:
        return {line.split()[0]: int(line.split()[1]) for line in f if len(line.split()) == 2}


def test_multicast_bus_delivers_to_the_other_members_in_order_and_never_off_the_machine():
    """Every frame reaches every other member, in order; a member's own frames are not handed back
    to it (counted as echoes); the members are counted; and no datagram is sent out of any network
    device (the kernel's count of IPv6 multicast packets sent does not move by the frames sent)."""
    ch = channel_for("udp_multicast", 0)
    a = open_port("udp_multicast", ch, 500000, serve=True)
    b = open_port("udp_multicast", ch, 500000)
    c = open_port("udp_multicast", ch, 500000, ids=(0x101,))
    n = 300
    try:
        assert a.peers() == 2 and b.peers() == 2
        before = _ip6_counters()
        for i in range(n):
            a.send(0x100 + i % 3, bytes([i % 256] * 8))
        got = [b.recv(5.0) for _ in range(n)]
        own = a.recv(0.3)
        only = []
        while (m := c.recv(0.3)) is not None:
            only.append(m)
        after = _ip6_counters()
    finally:
        for port in (a, b, c):
            port.close()
    assert [(m.arbitration_id, m.data[0]) for m in got] == [(0x100 + i % 3, i % 256) for i in range(n)]
    assert own is None and a.echoes == n
    assert [m.data[0] for m in only] == [i % 256 for i in range(1, n, 3)]
    assert after["Ip6OutMcastPkts"] - before["Ip6OutMcastPkts"] < n, (before, after)


def test_multicast_bus_drops_and_counts_datagrams_that_are_no_frame_without_pausing():
    """A flood of datagrams on the group that do not decode as frames (garbage bytes, empty,
    oversized) is dropped and counted, not raised as a bus error (on which the link pauses), and
    the genuine frame behind it is returned."""
    import socket
    ch = channel_for("udp_multicast", 1)
    group, port = multicast_group(ch)
    rx = open_port("udp_multicast", ch, 500000)
    tx = open_port("udp_multicast", ch, 500000)
    raw = socket.socket(socket.AF_INET6, socket.SOCK_DGRAM)
    raw.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_MULTICAST_HOPS, 0)
    junk = [b"garbage", b"", bytes(range(256)) * 4, b"\xc1" * 8] * 50
    try:
        for data in junk:
            raw.sendto(data, (group, port))
        tx.send(0x100, bytes(8))
        msg = rx.recv(5.0)
    finally:
        raw.close()
        for p in (rx, tx):
            p.close()
    assert msg is not None and msg.arbitration_id == 0x100
    assert rx.undecodable == len(junk)


class _FloodBus:
    """A bus whose every receive is junk (or, with ``echo``, the port's own frame), as under a
    flood faster than the port reads; it gives up after ``limit`` receives."""

    def __init__(self, echo_id=None, limit=1000):
        self.echo_id, self.limit, self.calls = echo_id, limit, 0

    def recv(self, timeout):
        self.calls += 1
        if self.calls > self.limit:
            return None
        if self.echo_id is not None:
            return can.Message(arbitration_id=self.echo_id, data=bytes(8), is_extended_id=False)
        raise can.CanOperationError("not a frame")      # python-can's decode failure: no OSError cause


def test_multicast_port_keeps_its_timeout_under_a_flood_of_junk_or_echoes():
    """recv(timeout) returns None once its time is up, however many dropped datagrams are still
    queued: a flood faster than the port reads cannot hold the bridge's bus thread."""
    for bus, counter in ((_FloodBus(), "undecodable"), (_FloodBus(echo_id=0x100), "echoes")):
        port = BusPort(bus)
        port.group, port.sent_ids = "ff01::4649:1", {0x100}     # a member of a group, as open_port makes it
        assert port.recv(0.0) is None
        assert bus.calls == 1 and getattr(port, counter) == 1, (counter, bus.calls)


def test_bus_log_replay_sends_the_logged_frames_in_order(tmp_path):
    path = str(tmp_path / "drive.blf")
    log = buslog.BusLog(path)
    hub = open_port("remote", f"ws://127.0.0.1:{port_for(3)}/", 500000, serve=True)
    frames = CODEC.measurement.encode(7, Driveline(load_params()).measure()) + CODEC.command.encode(
        7, safe_command(1.0))
    for fid, data in frames:
        log.log(hub.send(fid, data), rx=False)
    log.close()
    client = open_port("remote", f"ws://127.0.0.1:{port_for(3)}/", 500000)
    try:
        t0 = time.monotonic()
        while hub.peers() < 1 and time.monotonic() - t0 < 10:
            time.sleep(0.02)
        sent = buslog.replay(path, hub, ids=buslog.parse_ids("0x200-0x204"), realtime=False)
        got = [client.bus.recv(5.0) for _ in range(sent)]
    finally:
        client.close()
        hub.close()
    assert sent == 5
    assert [(m.arbitration_id, bytes(m.data)) for m in got] == frames[:5]


@pytest.mark.parametrize("suffix", [".asc", ".blf"])
def test_a_bus_log_written_from_two_threads_reads_back_every_frame(tmp_path, suffix):
    """The bridge logs its commands from the ROS thread and the measurements from its bus thread;
    python-can's writers interleave two threads' lines into frames that cannot be read back."""
    log = buslog.BusLog(str(tmp_path / ("two" + suffix)))
    n = 5000

    def write(fid, rx):
        for i in range(n):
            log.log(can.Message(arbitration_id=fid, data=i.to_bytes(8, "little"), is_extended_id=False), rx)

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)                     # hand the GIL over as often as it will go
    try:
        threads = [threading.Thread(target=write, args=(fid, fid > 0x200)) for fid in (0x100, 0x204)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(old)
    log.close()
    frames = buslog.read(log.path)
    for fid in (0x100, 0x204):
        assert [int.from_bytes(m.data, "little") for m in frames if m.arbitration_id == fid] == list(range(n))
    assert len(frames) == log.count == 2 * n


def test_a_client_that_names_its_ids_gets_only_those_frames_from_the_hub():
    hub = open_port("remote", f"ws://127.0.0.1:{port_for(5)}/", 500000, serve=True)
    every = open_port("remote", f"ws://127.0.0.1:{port_for(5)}/", 500000)
    some = open_port("remote", f"ws://127.0.0.1:{port_for(5)}/", 500000, ids=(0x100, 0x102))
    frames = CODEC.measurement.encode(7, Driveline(load_params()).measure()) + CODEC.command.encode(
        7, safe_command(1.0))
    try:
        t0 = time.monotonic()
        while hub.peers() < 2 and time.monotonic() - t0 < 10:
            time.sleep(0.02)
        for fid, data in frames + frames:
            hub.send(fid, data)
        got_every = [every.bus.recv(5.0) for _ in range(2 * len(frames))]
        got_some = [some.bus.recv(5.0) for _ in range(4)]
        extra = some.bus.recv(0.5)
    finally:
        some.close()
        every.close()
        hub.close()
    assert [(m.arbitration_id, bytes(m.data)) for m in got_every] == frames + frames
    wanted = [(fid, data) for fid, data in frames if fid in (0x100, 0x102)]
    assert [(m.arbitration_id, bytes(m.data)) for m in got_some] == wanted + wanted and extra is None


def test_bus_package_imports_no_ros():
    code = ("import sys, flywheel_hybrid.bus.ecu_sim, flywheel_hybrid.bus.buslog; "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'std_msgs', 'rosgraph_msgs')]; "
            "print(bad); sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
