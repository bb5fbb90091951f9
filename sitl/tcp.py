"""Non-blocking TCP accepting shared by the simulator's servers (MAVLink, DVL A50)."""

from __future__ import annotations

import socket


def accept_pending(listener: socket.socket, room: int) -> list[tuple[socket.socket, tuple[str, int]]]:
    """Every connection waiting on the non-blocking ``listener``, ready to use
    (non-blocking, TCP_NODELAY); beyond ``room`` new clients they are closed at once."""
    accepted: list[tuple[socket.socket, tuple[str, int]]] = []
    while True:
        try:
            sock, address = listener.accept()
        except OSError:  # BlockingIOError when none is left; any other error ends this poll too
            return accepted
        if len(accepted) >= room:
            sock.close()
            continue
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        accepted.append((sock, (str(address[0]), int(address[1]))))
