"""A real OSC receiver on loopback for the tests: a UDP socket read by a thread; python-osc
decodes what arrives."""

from __future__ import annotations

import socket
import threading
import time

from pythonosc import osc_packet


class Receiver:
    """A UDP socket on loopback, read by a thread, keeping every datagram; python-osc decodes."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.3)
        self.port = int(self.sock.getsockname()[1])
        self.datagrams: list[bytes] = []
        self.quiet = threading.Event()
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self) -> None:
        while True:
            try:
                self.datagrams.append(self.sock.recv(65536))
                self.quiet.clear()
            except TimeoutError:
                self.quiet.set()
            except OSError:
                return

    def drain(self) -> list[tuple[str, list[object]]]:
        time.sleep(0.05)
        self.quiet.clear()
        self.quiet.wait(5)
        msgs = []
        for d in self.datagrams:
            for m in osc_packet.OscPacket(d).messages:
                msgs.append((m.message.address, list(m.message.params)))
        self.datagrams_seen = len(self.datagrams)
        return msgs

    def close(self) -> None:
        self.sock.close()
        self.thread.join(2)
