"""The ``remote`` bus client's connection to its hub, over real loopback sockets (no DDS)."""
import socket
import threading

from flywheel_hybrid.bus.transport import open_port
from ports import loopback_port

# a loopback port of this file's own (block 30 is test_bus_ecu's)
PORT = loopback_port(43)


def _answer_with_the_request_then_serve_the_hub(listening: socket.socket, served: dict) -> None:
    """What a client sees on a TCP self-connection: its own request comes back as the answer.
    After one such answer the port is closed and the real hub serves it."""
    conn, _ = listening.accept()
    with conn:
        served["echoed"] = conn.recv(4096)
        conn.sendall(served["echoed"])
    listening.close()
    served["hub"] = open_port("remote", f"ws://127.0.0.1:{PORT}/", 500000, serve=True)


def test_a_client_whose_handshake_reads_back_its_own_request_retries_until_the_hub_answers():
    listening = socket.create_server(("127.0.0.1", PORT))
    served: dict = {}
    t = threading.Thread(target=_answer_with_the_request_then_serve_the_hub, args=(listening, served))
    t.start()
    client = None
    try:
        client = open_port("remote", f"ws://127.0.0.1:{PORT}/", 500000)
        t.join(30.0)
        assert served["echoed"].startswith(b"GET / HTTP/1.1"), served
        # connected to the hub itself: a frame crosses it
        client.send(0x100, bytes(range(8)))
        got = served["hub"].recv(5.0)
        assert got is not None and got.arbitration_id == 0x100 and bytes(got.data) == bytes(range(8)), got
    finally:
        t.join(30.0)
        if client is not None:
            client.close()
        if "hub" in served:
            served["hub"].close()
