"""The bus between processes: python-can, with the interface, channel and bit rate as parameters.

On a car: ``bus_interface: socketcan``, ``bus_channel: can0`` (or ``pcan``/``vector``), no code
change.  Here, with no SocketCAN (no ``vcan`` in these kernels) and python-can's own network
interface ``udp_multicast`` ruled out on the host (its multicast would leave through the
external interface), processes share a bus through **python-can-remote**: a small hub
(``can_remote.RemoteServer``, a python-can ``virtual`` bus behind a websocket server) bound to
127.0.0.1, and every process a ``remote`` client (``ws://127.0.0.1:PORT/``).  Why this one:
it is a registry package that registers itself as a python-can interface (``remote``), so the
bridge and the ECU open it exactly as they would open ``socketcan``; frames travel in order
over loopback TCP (a binary frame encoding, Nagle off on both ends here), and nothing but
loopback is touched: :func:`open_port` refuses a ``remote`` URL whose host is not a loopback
address.  The ECU simulator serves the hub (``--serve-bus``), as the car's wiring would exist
before any controller joins, and its own port is the hub's in-process ``virtual`` bus.
"""
from __future__ import annotations

import ipaddress
import socket
import threading
import time
from urllib.parse import urlparse

import can

CONNECT_TIMEOUT_S = 20.0        # a client retries the hub this long (the ECU may start after the bridge)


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


class BusPort:
    """One process's attachment to the vehicle bus: ``bus`` (a python-can bus) and ``close()``."""

    def __init__(self, bus: can.BusABC, server=None, thread=None):
        self.bus = bus
        self.server = server
        self.thread = thread

    def peers(self) -> int | None:
        """Clients connected to the hub this port serves (None when it serves none)."""
        return None if self.server is None else len(self.server.clients)

    def send(self, frame_id: int, data: bytes) -> can.Message:
        """Send one standard-id frame; returns the message (for the bus log)."""
        msg = can.Message(arbitration_id=frame_id, data=data, is_extended_id=False, timestamp=time.time(),
                          is_rx=False)
        self.bus.send(msg)
        return msg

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
        ``remote`` only: also serve the loopback hub at ``channel`` and attach to it in-process.
    ids : iterable of int, optional
        Receive only frames with these standard ids (python-can ``can_filters``: in the kernel on
        ``socketcan``; for a ``remote`` client the hub applies them, so the frames left out never
        cross the websocket).  Default: every frame.
    """
    filters = id_filters(ids)
    if interface != "remote":
        if serve:
            raise BusConfigError(f"--serve-bus needs bus_interface 'remote', not {interface!r}")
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
        except (ConnectionError, OSError):
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)
    bus.socket.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return BusPort(bus)
