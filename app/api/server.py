"""uvicorn on a socket bound before it starts: the port is known at once (port 0 picks a free one), a
busy port fails here with a clear error, and the server can run in a thread (tests, scripts, benchmarks)
or in the main thread (``millforce serve``, which gets Ctrl-C)."""

from __future__ import annotations

import contextlib
import socket
import threading
import time

import uvicorn
from fastapi import FastAPI


def bind(host: str = "127.0.0.1", port: int = 0) -> socket.socket:
    """A listening TCP socket on host:port (OSError when the port is taken or the host unknown)."""
    infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    family, kind, proto, _, addr = infos[0]
    sock = socket.socket(family, kind, proto)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # restart at once after a stop
        sock.bind(addr)
        sock.listen(128)
    except OSError:
        sock.close()
        raise
    sock.set_inheritable(True)
    return sock


class Server:
    """One uvicorn server for ``app`` on a pre-bound socket."""

    def __init__(
        self, app: FastAPI, host: str = "127.0.0.1", port: int = 0, *, log_level: str = "warning"
    ) -> None:
        self.sock = bind(host, port)
        self.host = host
        self.port: int = self.sock.getsockname()[1]
        # No permessage-deflate: compressing 30 telemetry frames a second per client costs the event
        # loop more CPU than the loop thread can spare on 2 cores (benchmarks/bench_load.py shows the
        # overruns); the frames are a few kB, nothing for loopback or a LAN.
        config = uvicorn.Config(app, log_level=log_level, timeout_graceful_shutdown=1, lifespan="on",
                                ws_ping_interval=None, ws_per_message_deflate=False)  # fmt: skip
        self.server = uvicorn.Server(config)
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}"

    def run(self) -> None:
        """Serve in this thread until :meth:`stop` (or, in the main thread, Ctrl-C)."""
        try:
            self.server.run(sockets=[self.sock])
        finally:
            with contextlib.suppress(OSError):
                self.sock.close()

    def start(self, timeout: float = 10.0) -> Server:
        """Serve in a background thread; returns once the server accepts connections."""
        self._thread = threading.Thread(target=self.run, name="millforce-uvicorn", daemon=True)
        self._thread.start()
        t_end = time.monotonic() + timeout
        while not self.server.started:
            if not self._thread.is_alive():
                raise RuntimeError("the server thread ended during start-up")
            if time.monotonic() > t_end:
                raise TimeoutError("the server did not start")
            time.sleep(0.01)
        return self

    def stop(self, timeout: float = 2.0) -> bool:
        """Ask uvicorn to exit and join its thread; returns whether it ended in time."""
        self.server.should_exit = True
        if self._thread is None:
            return True
        self._thread.join(timeout)
        return not self._thread.is_alive()
