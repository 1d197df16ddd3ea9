"""Request-body size limit as a pure ASGI middleware.

`BaseHTTPMiddleware` (``@app.middleware("http")``) sees a request only after Starlette's multipart
parser has spooled the whole body, and a chunked upload has no Content-Length to check first
(issue 16 #13: 400 MiB spooled to disk before the 413). This middleware counts the body as the
application pulls it: a declared Content-Length over the limit is refused before anything is read,
and an undeclared one stops being read at the limit (RFC 9110 §15.5.14, 413 Content Too Large:
the server may close the connection rather than read the rest; OWASP API4:2023).
"""

from __future__ import annotations

import json
from collections.abc import Awaitable, Callable
from typing import Any

Message = dict[str, Any]
ASGIApp = Callable[
    [dict, Callable[[], Awaitable[Message]], Callable[[Message], Awaitable[None]]], Awaitable[None]
]


class BodyTooLarge(Exception):
    """Raised into the application when it reads past the limit."""


class BodySizeLimit:
    def __init__(self, app: ASGIApp, max_bytes: int, detail: str = "request body too large") -> None:
        self.app = app
        self.max_bytes = int(max_bytes)
        self.body = json.dumps({"detail": detail}).encode()

    async def _refuse(self, send) -> None:
        await send(
            {
                "type": "http.response.start",
                "status": 413,
                "headers": [
                    (b"content-type", b"application/json"),
                    (b"content-length", str(len(self.body)).encode()),
                    (b"connection", b"close"),
                ],
            }
        )
        await send({"type": "http.response.body", "body": self.body})

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        for name, value in scope.get("headers", ()):
            if name.lower() == b"content-length":
                if not value.isdigit() or int(value) > self.max_bytes:
                    await self._refuse(send)
                    return
        seen = 0
        over = False
        started = False

        async def limited_receive() -> Message:
            nonlocal seen, over
            if over:
                raise BodyTooLarge()
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.max_bytes:
                    over = True
                    raise BodyTooLarge()
            return message

        async def guarded_send(message: Message) -> None:
            nonlocal started
            if over:
                return  # the application's answer to a truncated body is replaced by our 413
            started = started or message["type"] == "http.response.start"
            await send(message)

        try:
            await self.app(scope, limited_receive, guarded_send)
        except BodyTooLarge:
            pass
        if over and not started:
            await self._refuse(send)
