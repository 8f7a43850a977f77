"""The bus between processes: python-can, with the interface, channel and bit rate as parameters.

On a car: ``bus_interface: socketcan``, ``bus_channel: can0`` (or ``pcan``/``vector``), no code
change.  Here, with no SocketCAN (no ``vcan`` in these kernels), processes share a bus through
one of two host-local python-can interfaces, opened exactly as ``socketcan`` would be:

- **udp_multicast** (the default; python-can's own network interface): every process joins an
  *interface-local* IPv6 multicast group (``ff01::/16``; channel ``[ff01::4648:N]:PORT``) with
  hop limit 0, and there is no hub.  Linux hands such a datagram to the sockets of this machine
  that joined the group, then discards it before any device (hop limit 0; the interface-local
  scope would also stop it on any non-loopback device), and sends no MLD report for the group:
  nothing leaves the machine.  :func:`multicast_group` refuses any other group.  One datagram
  per frame, read by the receiving process itself.  Every member gets its own frames back
  (multicast loopback); :meth:`BusPort.recv` drops a frame with an id the port has sent itself,
  as a CAN controller does not receive its own transmissions (``echoes``).
- **remote** (python-can-remote, a registry package that registers the interface): a small hub
  (``can_remote.RemoteServer``, a python-can ``virtual`` bus behind a websocket server) bound to
  127.0.0.1, served by the ECU simulator (``--serve-bus``; its own port is the hub's in-process
  ``virtual`` bus), every other process a client (``ws://127.0.0.1:PORT/``); frames travel in
  order over loopback TCP (binary frame encoding, Nagle off), and :func:`open_port` refuses a
  ``remote`` URL whose host is not a loopback address.

Side by side in one command (``scripts/bench_bus.py --interface remote,udp_multicast``), the
bridge's command frames reach the bus in about 0.6 against 1.0 ms (p50) on the two:
docs/VEHICLE_BUS.md.
"""
from __future__ import annotations

import http.client
import ipaddress
import socket
import threading
import time
from urllib.parse import urlparse

import can

CONNECT_TIMEOUT_S = 20.0        # a client retries the hub this long (the ECU may start after the bridge)
BUS_PORT_BASE = 46000           # the host-local bus of run N (a graph's domain id) uses port BUS_PORT_BASE + N
GROUP_PREFIX = "ff01::4648"     # ... and, on udp_multicast, the interface-local group ff01::4648:N ("FH")
HOST_LOCAL = ("remote", "udp_multicast")   # the interfaces that connect processes on one machine
RECEIVE_BUFFER_BYTES = 4 << 20  # udp_multicast: socket receive buffer asked for (the kernel caps it at
#                                 net.core.rmem_max): frames a member has not read yet wait there, and
#                                 a datagram that finds it full is lost (the E2E counters then see it)


class BusConfigError(ValueError):
    """A bus configuration was refused (the message says why)."""


def loopback_address(channel: str) -> tuple[str, int]:
    """(host, port) of a ``remote`` channel URL; refuses anything but a loopback host."""
    url = urlparse(channel if "://" in channel else "ws://" + channel)
    host, port = url.hostname or "", url.port
    try:
        ok = host == "localhost" or ipaddress.ip_address(host).is_loopback
    except ValueError:
        ok = False
    if not ok or port is None:
        raise BusConfigError(f"bus channel {channel!r}: the 'remote' bus must be a loopback URL"
                             " ws://127.0.0.1:PORT/ (traffic stays on this machine)")
    return host, port


def run_channel(interface: str, run_id: int) -> str:
    """The host-local bus channel of run ``run_id`` (a graph's domain id) on ``interface``."""
    if interface == "remote":
        return f"ws://127.0.0.1:{BUS_PORT_BASE + run_id}/"
    if interface == "udp_multicast":
        return f"[{GROUP_PREFIX}:{run_id:x}]:{BUS_PORT_BASE + run_id}"
    raise BusConfigError(f"bus_interface {interface!r} has no host-local channel (a car's bus is wired: "
                         f"name its channel); host-local interfaces: {', '.join(HOST_LOCAL)}")


def multicast_group(channel: str) -> tuple[str, int]:
    """(group, port) of a ``udp_multicast`` channel ``[ff01::...]:PORT``; refuses any group that
    is not interface-local (``ff01::/16``, which the kernel never sends off this machine)."""
    group, _, port = channel.rpartition(":")
    group = group.strip("[]") if group.startswith("[") and group.endswith("]") else ""
    try:
        addr = ipaddress.IPv6Address(group)
        ok = addr.is_multicast and (int(addr) >> 112) & 0xF == 1 and port.isdigit() and 0 < int(port) < 65536
    except ValueError:
        ok = False
    if not ok:
        raise BusConfigError(f"bus channel {channel!r}: the 'udp_multicast' bus must be an interface-local "
                             "IPv6 group [ff01::...]:PORT (delivered on this machine only)")
    return str(addr), int(port)


def group_members(group: str) -> int:
    """Sockets of this machine that have joined the IPv6 multicast ``group`` (``/proc/net/igmp6``)."""
    key = ipaddress.IPv6Address(group).exploded.replace(":", "")
    n = 0
    try:
        with open("/proc/net/igmp6", encoding="ascii") as f:
            for line in f:
                fields = line.split()
                if len(fields) >= 4 and fields[2] == key:
                    n += int(fields[3])
    except OSError:
        return 0
    return n


def _grow_receive_buffer(fd: int, nbytes: int) -> None:
    """Ask for an ``nbytes`` receive buffer on socket ``fd`` (python-can's own socket, through a
    duplicate of its descriptor; the kernel caps it)."""
    s = socket.fromfd(fd, socket.AF_INET6, socket.SOCK_DGRAM)
    try:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, nbytes)
    finally:
        s.close()


class BusPort:
    """One process's attachment to the vehicle bus: ``bus`` (a python-can bus), ``send``,
    ``recv`` and ``close()``."""

    def __init__(self, bus: can.BusABC, server=None, thread=None, group: str | None = None):
        self.bus = bus
        self.server = server
        self.thread = thread
        self.group = group              # udp_multicast: the group; every member gets its own frames back
        self.sent_ids: set[int] = set()
        self.echoes = 0                 # own frames dropped on receipt (udp_multicast)
        self.undecodable = 0            # datagrams on the group that are no frame, dropped (udp_multicast)
        if group is not None:
            _grow_receive_buffer(bus.fileno(), RECEIVE_BUFFER_BYTES)

    def peers(self) -> int | None:
        """Other processes on the bus this port serves: the hub's clients (``remote``), the other
        members of the group (``udp_multicast``); None when it serves none."""
        if self.server is not None:
            return len(self.server.clients)
        if self.group is not None:
            return max(0, group_members(self.group) - 1)
        return None

    def send(self, frame_id: int, data: bytes) -> can.Message:
        """Send one standard-id frame; returns the message (for the bus log)."""
        msg = can.Message(arbitration_id=frame_id, data=data, is_extended_id=False, timestamp=time.time(),
                          is_rx=False)
        self.sent_ids.add(frame_id)
        self.bus.send(msg)
        return msg

    def recv(self, timeout_s: float) -> can.Message | None:
        """The next frame from another sender within ``timeout_s`` (None if none): on a bus that
        hands a member its own frames back, those (ids this port has sent) are dropped, and so is
        a datagram on the group that does not decode as a frame (counted; the bus is not broken,
        so it is not raised as a bus error, which the link answers by pausing)."""
        if self.group is None:
            return self.bus.recv(timeout_s)
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            try:
                msg = self.bus.recv(max(0.0, left))
            except can.CanOperationError as e:
                if isinstance(e.__cause__, OSError):      # the socket itself failed
                    raise
                self.undecodable += 1
            else:
                if msg is None or msg.arbitration_id not in self.sent_ids:
                    return msg
                self.echoes += 1
            if left <= 0.0:     # a flood of such datagrams cannot hold the caller past its timeout
                return None

    def close(self) -> None:
        """Leave the bus (and stop the hub this port serves)."""
        try:
            self.bus.shutdown()
        except OSError:          # the hub closed the connection first (it ends after its results):
            can.BusABC.shutdown(self.bus)       # the connection is gone; mark the bus shut down all the same
        finally:
            if self.server is not None:
                self.server.shutdown()
                self.server.server_close()


def id_filters(ids) -> list[dict] | None:
    """python-can ``can_filters`` that pass exactly these standard ids (None: every frame)."""
    if ids is None:
        return None
    return [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in sorted(ids)]


def open_port(interface: str, channel: str, bitrate: int, serve: bool = False, ids=None) -> BusPort:
    """Attach to the vehicle bus.

    Parameters
    ----------
    interface, channel, bitrate
        python-can configuration (``bus_interface``, ``bus_channel``, ``bus_bitrate``).
    serve : bool
        ``remote``: also serve the loopback hub at ``channel`` and attach to it in-process
        (``udp_multicast`` has no hub: the same as not serving).
    ids : iterable of int, optional
        Receive only frames with these standard ids (python-can ``can_filters``: in the kernel on
        ``socketcan``; for a ``remote`` client the hub applies them, so the frames left out never
        cross the websocket).  Default: every frame.
    """
    filters = id_filters(ids)
    if interface == "udp_multicast":         # no hub to serve: every process joins the group
        group, port = multicast_group(channel)
        return BusPort(can.Bus(interface="udp_multicast", channel=group, port=port, hop_limit=0, fd=False,
                               can_filters=filters), group=group)
    if interface != "remote":
        if serve:
            raise BusConfigError(f"--serve-bus needs a host-local bus_interface ({', '.join(HOST_LOCAL)}), "
                                 f"not {interface!r}")
        return BusPort(can.Bus(interface=interface, channel=channel, bitrate=bitrate, can_filters=filters))
    host, port = loopback_address(channel)
    if serve:
        from can_remote import RemoteServer
        hub_channel = f"flywheel_hybrid_{port}"
        server = RemoteServer(host=host, port=port, interface="virtual", channel=hub_channel)
        thread = threading.Thread(target=server.serve_forever, name="bus-hub", daemon=True)
        thread.start()
        return BusPort(can.Bus(interface="virtual", channel=hub_channel, bitrate=bitrate, can_filters=filters),
                       server, thread)
    deadline = time.monotonic() + CONNECT_TIMEOUT_S
    while True:
        try:
            # the configuration goes to the hub, which opens this client's channel with it
            bus = can.Bus(interface="remote", channel=f"ws://{host}:{port}/", bitrate=bitrate, can_filters=filters)
            break
        except (ConnectionError, OSError, http.client.HTTPException):
            # refused: the hub is not up yet.  HTTPException: no hub's answer either, e.g. a TCP
            # self-connection: with the hub's port in the host's ephemeral range and nobody
            # listening yet, the kernel can give this client that very port as its source port,
            # the connection meets itself and the handshake reads back its own request
            # ("GET / HTTP/1.1": BadStatusLine; a CI run hit it).  Retried the same way.
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)
    bus.socket.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return BusPort(bus)
