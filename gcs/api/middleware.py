"""Pure ASGI middleware that runs before FastAPI reads a request: the body limit, the token, and the last
resort for unforeseen errors.

Order, outermost first (gcs.main installs them):
1. ErrorBoundary: an exception nothing else handled becomes a JSON 500, logged with its traceback, and is
   not raised on to the server. Starlette's own last resort re-raises it, and uvicorn then drops the
   client's keep-alive connection: every later request on it failed.
2. BodyLimit: a Content-Length over RECOVERY_MAX_BODY_BYTES is a 413 before a byte of the body is read; a
   body without one (chunked) is counted as it arrives and cut off with a 413 at the limit. Both 413s close
   the connection, since the rest of the body is still on its way and is not worth reading.
3. BearerToken: with RECOVERY_API_TOKEN set, a request without the token is a 401 before its body is read,
   so an unauthenticated client learns nothing from validation errors and cannot make the service parse
   its bodies.
"""

from __future__ import annotations

import contextlib
import hmac
import json
import logging
from collections.abc import Awaitable, Callable, Iterable, MutableMapping, Sequence
from typing import Any

log = logging.getLogger("gcs.main")

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]

# Routes open without the token: liveness, the API's own documentation, and the console's page and static files
# (gcs.api.routes.console: they hold no data, and the page must load to ask for the token).
OPEN_PATHS = frozenset({"/health", "/docs", "/docs/oauth2-redirect", "/redoc", "/openapi.json", "/"})
OPEN_PREFIXES = ("/console/",)


async def send_json(
    send: Send, status: int, body: dict[str, object], headers: Sequence[tuple[bytes, bytes]] = ()
) -> None:
    content = json.dumps(body).encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", str(len(content)).encode()),
                *headers,
            ],
        }
    )
    await send({"type": "http.response.body", "body": content})


def _header(scope: Scope, name: bytes) -> bytes | None:
    headers: Iterable[tuple[bytes, bytes]] = scope.get("headers", ())  # ASGI: (name, value) byte pairs
    for key, value in headers:
        if key.lower() == name:
            return value
    return None


class ErrorBoundary:
    def __init__(self, app: ASGIApp):
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = False

        async def tracked_send(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, receive, tracked_send)
        except Exception as error:  # the last resort: every error is JSON, and the connection lives on
            log.error("unhandled error on %s %s", scope.get("method"), scope.get("path"), exc_info=error)
            if started:
                return  # half a response is out; the server ends this connection itself
            await send_json(
                send,
                500,
                {
                    "error": "internal error: the service log has the traceback",
                    "detail": {"kind": "internal", "exception": type(error).__name__, "path": scope.get("path", "")},
                },
            )


class BodyTooLargeError(Exception):
    """Raised into the app's receive() when the body passes the limit (BodyLimit answers 413)."""


class BodyLimit:
    def __init__(self, app: ASGIApp, max_body_bytes: int):
        self.app = app
        self.max_body_bytes = max_body_bytes

    def _too_large(self) -> dict[str, object]:
        return {
            "error": f"the request body is larger than {self.max_body_bytes} bytes (RECOVERY_MAX_BODY_BYTES)",
            "detail": {"kind": "body_too_large", "max_body_bytes": self.max_body_bytes},
        }

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = _header(scope, b"content-length")
        # The HTTP server has already refused a Content-Length that is not a number.
        if declared is not None and declared.strip().isdigit() and int(declared) > self.max_body_bytes:
            await send_json(send, 413, self._too_large(), [(b"connection", b"close")])
            return
        received_bytes = 0
        over = False
        started = False

        async def counted_receive() -> Message:
            nonlocal received_bytes, over
            message = await receive()
            if message["type"] == "http.request":
                received_bytes += len(message.get("body", b""))
                if received_bytes > self.max_body_bytes:
                    over = True
                    raise BodyTooLargeError(f"more than {self.max_body_bytes} bytes")
            return message

        async def guarded_send(message: Message) -> None:
            nonlocal started
            if over:
                return  # the app's answer to a body cut short is replaced by the 413
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        with contextlib.suppress(BodyTooLargeError):  # raised into the app by counted_receive, answered here
            await self.app(scope, counted_receive, guarded_send)
        if over and not started:
            await send_json(send, 413, self._too_large(), [(b"connection", b"close")])


class BearerToken:
    def __init__(self, app: ASGIApp, token: str | None):
        self.app = app
        self._token = token.encode() if token is not None else None

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        path = scope.get("path", "")
        if scope["type"] != "http" or self._token is None or path in OPEN_PATHS or path.startswith(OPEN_PREFIXES):
            await self.app(scope, receive, send)
            return
        scheme, _, given = (_header(scope, b"authorization") or b"").partition(b" ")
        # compare_digest: the time taken does not reveal how much of the token was right.
        if scheme.lower() == b"bearer" and hmac.compare_digest(given.strip(), self._token):
            await self.app(scope, receive, send)
            return
        headers = [(b"www-authenticate", b"Bearer")]
        if _header(scope, b"transfer-encoding") is not None:
            # A body of unknown length the server would otherwise read to its end to keep the connection.
            headers.append((b"connection", b"close"))
        await send_json(
            send,
            401,
            {
                "error": "missing or wrong bearer token: send 'Authorization: Bearer <RECOVERY_API_TOKEN>'",
                "detail": {"kind": "unauthorized"},
            },
            headers,
        )
