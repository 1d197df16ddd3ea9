"""The demo waits out a capture service that does not answer yet (busy or still starting) instead of
crashing on the first unanswered status request; it gives up with a clear error at its deadline."""

from __future__ import annotations

import json
import socket
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import httpx  # noqa: F401 - imported before the clock starts: _wait_counted imports it lazily
import pytest

from survey.field_demo import DemoError, _wait_counted


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class _Yield(BaseHTTPRequestHandler):
    def log_message(self, *a: object) -> None:
        pass

    def do_GET(self) -> None:
        body = json.dumps({"n_pending": 0, "n_counted": 1, "n_captures": 1}).encode()
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)


def test_service_that_comes_up_late_is_waited_for():
    port = _free_port()
    servers: list[ThreadingHTTPServer] = []

    def come_up() -> None:
        time.sleep(2.0)  # nothing listens for two seconds: connection refused
        srv = ThreadingHTTPServer(("127.0.0.1", port), _Yield)
        servers.append(srv)
        srv.serve_forever()

    threading.Thread(target=come_up, daemon=True).start()
    try:
        body = _wait_counted(f"http://127.0.0.1:{port}", [], "m", 20.0)
        assert body["n_pending"] == 0 and body["n_counted"] == 1
    finally:
        for srv in servers:
            srv.shutdown()


def test_service_that_never_answers_is_a_clear_error():
    with pytest.raises(
        DemoError, match=r"did not count 0 photos within 1 s \(\d+ status requests unanswered\)"
    ):
        _wait_counted(f"http://127.0.0.1:{_free_port()}", [], "m", 1.0)
