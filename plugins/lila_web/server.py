"""The operator's page served from the session: one HTML page and one WebSocket, on a Starlette app run by
uvicorn in a background thread (its own asyncio loop), so the control loop never waits on a browser.

The page's JSON messages go to ``on_message`` (which answers None, or why it refuses); status and events go out
as JSON text, camera frames as binary JPEG. A slow browser gets the newest status and frame, never a backlog.
What the server itself decides, before ``on_message``: the allowances of instructions and events (kept per
client address, so a reconnect does not refill them), and which one page drives the pad.
"""
from __future__ import annotations

import asyncio
import contextlib
import hmac
import ipaddress
import json
import logging
import socket
import ssl
import threading
import time
from collections import deque
from collections.abc import Callable
from importlib import resources
from typing import Any
from urllib.parse import parse_qs

from lila_core import LilaError
from lila_core.speech import screen

log = logging.getLogger("lila.web")

#: the largest message the page may send (an instruction is at most 300 characters)
MAX_MESSAGE = 2048
#: instructions one client may send: this many per second, and this many at once
INSTRUCTIONS_PER_S = 2.0
INSTRUCTION_BURST = 2
#: core events but STOP (reset, gripper, mode) and "take over" one client may send: per second, and at once
EVENTS_PER_S = 4.0
EVENT_BURST = 4
#: client addresses whose allowances are kept; beyond it, those refilled to the full are forgotten
MAX_CLIENTS_KEPT = 256
#: the page's buttons that, when the page's pad is the session's input, come in the pad's own frames
PAD_BUTTONS = frozenset({"reset", "gripper", "mode"})

def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _is_stop(text: Any) -> bool:
    """A typed STOP is never rate-limited."""
    return isinstance(text, str) and len(text) <= MAX_MESSAGE and screen(text).kind == "stop"


def _no_constants(name: str) -> Any:
    raise ValueError(f"{name} is not a number a page may send")


def _clock() -> float:
    """The allowances' clock (a test freezes it: no refill, so exactly the burst gets through)."""
    return time.monotonic()


class _Bucket:
    """A token bucket: ``burst`` at once, refilled at ``rate`` a second."""

    def __init__(self, rate: float, burst: int) -> None:
        self.rate, self.burst = rate, float(burst)
        self.tokens, self.checked = self.burst, _clock()

    def _refill(self) -> None:
        now = _clock()
        self.tokens = min(self.burst, self.tokens + (now - self.checked) * self.rate)
        self.checked = now

    def take(self) -> bool:
        self._refill()
        if self.tokens < 1.0:
            return False
        self.tokens -= 1.0
        return True

    @property
    def full(self) -> bool:
        self._refill()
        return self.tokens >= self.burst


class _Allowance:
    """What one client (one remote address) may still send. Kept by address, not by connection: a page, or a
    script with its link, that reconnects must not start a fresh allowance each time."""

    def __init__(self) -> None:
        self.instructions = _Bucket(INSTRUCTIONS_PER_S, INSTRUCTION_BURST)
        self.events = _Bucket(EVENTS_PER_S, EVENT_BURST)


class _Client:
    """One open page (one WebSocket connection): what is waiting to be sent to it, where it comes from, and
    what it was last told of the pad (so a watching page is told once, not at 20 Hz)."""

    def __init__(self, address: str) -> None:
        self.address = address
        self.wake = asyncio.Event()
        self.messages: deque[dict] = deque(maxlen=64)
        self.status: dict | None = None
        self.frame: bytes | None = None
        self.told: dict | None = None  # the last "driver" message sent to it


def _header(scope: dict, name: bytes) -> str | None:
    for key, value in scope.get("headers", []):
        if key == name:
            return value.decode("latin-1")
    return None


def _hostname(netloc: str) -> str:
    """``host[:port]`` or ``[v6]:port`` -> the host, lower case, without brackets."""
    netloc = netloc.strip().lower()
    if netloc.startswith("["):
        return netloc[1:].split("]", 1)[0]
    return netloc.rsplit(":", 1)[0] if netloc.count(":") == 1 else netloc


def _origin(text: str) -> str:
    """An origin in one spelling: lower case, no trailing slash, no default port (http :80, https :443)."""
    text = text.strip().rstrip("/").lower()
    for scheme, port in (("http://", ":80"), ("https://", ":443")):
        if text.startswith(scheme) and text.endswith(port):
            return text[: -len(port)]
    return text


def _is_ip(host: str) -> bool:
    try:
        ipaddress.ip_address(host)
        return True
    except ValueError:
        return False


class Guard:
    """ASGI middleware in front of the page and its WebSocket, in the order a request meets them:

    1. ``Host`` must name this server (the bound address, ``localhost``, any IP literal when bound to every
       interface, or ``allow_hosts``): a DNS-rebinding page reaches us under its own name, and is refused 403;
    2. a WebSocket, and any request but GET/HEAD, must come from the page's own origin (``http://`` + the
       ``Host`` it asked for) or one of ``allow_origins``: another page open in the same browser is refused 403,
       whatever token it has; a client that sends no ``Origin`` is not a browser, and needs the token like any;
    3. with a token, every request carries it (``?token=`` or ``Authorization: Bearer``), else 401.

    Every refusal is logged with the client's address, the host and the origin, never with the token.
    """

    def __init__(self, app: Any, token: str | None, bound: str, allow_hosts: tuple[str, ...] = (),
                 allow_origins: tuple[str, ...] = ()):
        self.app, self.token = app, token
        self.bound = bound.lower()
        self.wildcard = _is_ip(bound) and ipaddress.ip_address(bound).is_unspecified
        self.hosts = {"localhost", self.bound, *(_hostname(h) for h in allow_hosts)}
        self.origins = {_origin(o) for o in allow_origins}

    def _host_ok(self, host: str | None) -> bool:
        if host is None:
            return False
        name = _hostname(host)
        return name in self.hosts or (self.wildcard and _is_ip(name))

    def _origin_ok(self, origin: str | None, host: str) -> bool:
        if origin is None:
            return True
        origin = _origin(origin)
        return origin in (_origin(f"http://{host}"), _origin(f"https://{host}")) or origin in self.origins

    def _authorized(self, scope: dict) -> bool:
        if self.token is None:
            return True
        given = parse_qs(scope.get("query_string", b"").decode("latin-1")).get("token", [None])[0]
        if given is None:
            auth = _header(scope, b"authorization") or ""
            if auth.lower().startswith("bearer "):
                given = auth[7:].strip()
        return given is not None and hmac.compare_digest(given.encode(), self.token.encode())

    def check(self, scope: dict) -> tuple[int, str] | None:
        """None when the request may pass; otherwise the status and the reason."""
        host = _header(scope, b"host")
        if not self._host_ok(host):
            return 403, f"Host {host!r} is not this server (a page under another name: DNS rebinding?)"
        origin = _header(scope, b"origin")
        changes = scope["type"] == "websocket" or scope.get("method", "GET") not in ("GET", "HEAD")
        if changes and not self._origin_ok(origin, host):  # type: ignore[arg-type]
            return 403, f"Origin {origin!r} is not this page's own (another web page?)"
        if not self._authorized(scope):
            return 401, "no valid token"
        return None

    async def __call__(self, scope: dict, receive: Callable, send: Callable) -> None:
        refused = self.check(scope) if scope["type"] in ("http", "websocket") else None
        if refused is None:
            await self.app(scope, receive, send)
            return
        status, reason = refused
        client = (scope.get("client") or ("?", 0))[0]
        log.warning("web page: refused a %s request from %s (Host %r, Origin %r): %s", scope["type"], client,
                    _header(scope, b"host"), _header(scope, b"origin"), reason)
        if status == 401:
            body = b"401 Unauthorized: open the link printed at the start of the session (it carries ?token=...)\n"
        else:
            body = f"403 Forbidden: {reason}\n".encode()
        headers = [(b"content-type", b"text/plain; charset=utf-8"), (b"connection", b"close")]
        if status == 401:
            headers.append((b"www-authenticate", b"Bearer"))
        if scope["type"] == "http":
            await send({"type": "http.response.start", "status": status, "headers": headers})
            await send({"type": "http.response.body", "body": body})
            return
        await receive()  # websocket.connect
        if "websocket.http.response" in scope.get("extensions", {}):
            await send({"type": "websocket.http.response.start", "status": status, "headers": headers})
            await send({"type": "websocket.http.response.body", "body": body})
        else:
            await send({"type": "websocket.close", "code": 1008})


class OperatorPage:
    """The server of one session's page. ``tls`` (certificate file, key file) serves it over HTTPS and WSS."""

    def __init__(self, host: str, port: int, token: str | None, on_message: Callable[[dict], str | None],
                 allow_hosts: tuple[str, ...] = (), allow_origins: tuple[str, ...] = (),
                 tls: tuple[str, str] | None = None, require_enable: bool = False):
        self.host, self.port, self.token, self.on_message = host, port, token, on_message
        self.allow_hosts, self.allow_origins, self.tls = allow_hosts, allow_origins, tls
        self.clients: set[_Client] = set()
        self.allowances: dict[str, _Allowance] = {}  # by client address; touched on the server's thread only
        self.driver: _Client | None = None  # the one page whose pad positions are used
        #: ``enable``: the session's dead-man switch must be held (safety.require_enable), so pages show theirs
        self.hello: dict = {"type": "hello", "pad": False, "enable": require_enable}
        self.last: dict[str, dict] = {}  # the newest status and event of each kind, for a page that joins late
        self.last_lock = threading.Lock()  # written by the display's thread, read by the server's as a page joins
        self.pad_axes: tuple[float, ...] = (0.0, 0.0)
        self.pad_t: float | None = None  # perf_counter of the newest pad message
        self.pad_enable = False  # the newest pad message had the page's hold-to-move control held
        self.pad_presses: set[str] = set()  # the driving page's buttons, for the pad's next frame
        self.pad_lock = threading.Lock()
        self.refusals = 0
        self._loop: asyncio.AbstractEventLoop | None = None
        self._ready = threading.Event()
        self._server: Any = None
        self._thread: threading.Thread | None = None
        self.html = resources.files(__package__).joinpath("page.html").read_text(encoding="utf-8")

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        scheme = "https" if self.tls else "http"
        return f"{scheme}://{host}:{self.port}/" + (f"?token={self.token}" if self.token else "")

    # -- the app -----------------------------------------------------------------------------------------
    def _app(self) -> Any:
        from starlette.applications import Starlette
        from starlette.responses import HTMLResponse
        from starlette.routing import Route, WebSocketRoute

        async def page(request: Any) -> HTMLResponse:
            # Connection: close, as for every answer here: a page load is one request, and Chromium's reload
            # of the page hung on a connection kept alive after uvicorn had closed it as idle (5 s)
            return HTMLResponse(self.html, headers={"Cache-Control": "no-store", "Connection": "close",
                                                    "Content-Security-Policy": "default-src 'self'; "
                                                    "img-src 'self' blob: data:; style-src 'unsafe-inline'; "
                                                    "script-src 'unsafe-inline'; connect-src 'self'"})

        @contextlib.asynccontextmanager
        async def lifespan(app: Any):  # type: ignore[no-untyped-def]
            self._loop = asyncio.get_running_loop()
            self._ready.set()
            yield

        app = Starlette(routes=[Route("/", page), WebSocketRoute("/ws", self._socket)], lifespan=lifespan)
        return Guard(app, self.token, self.host, self.allow_hosts, self.allow_origins)

    async def _socket(self, websocket: Any) -> None:
        await websocket.accept()
        client = _Client(websocket.client.host if websocket.client else "?")
        client.messages.append(self.hello)
        with self.last_lock:
            client.messages.extend(self.last.values())
        if self.hello["pad"]:  # who drives the pad: a page that was watching stays so until its person asks
            self._tell(client)
        client.wake.set()
        self.clients.add(client)
        sender = asyncio.create_task(self._send(websocket, client))
        try:
            while True:
                message = await websocket.receive()
                if message["type"] == "websocket.disconnect":
                    break
                reason = self._handle(message.get("text"), client)
                if reason is not None:
                    self.refusals += 1
                    if self.refusals <= 5 or self.refusals % 100 == 0:
                        log.warning("web page: refused a message (%d so far): %s", self.refusals, reason)
                    client.messages.append({"type": "refused", "reason": reason})
                    client.wake.set()
        finally:
            self.clients.discard(client)
            sender.cancel()
            if self.driver is client:  # the pad is free: the next page to send a position drives it
                self._drive(None)

    def _handle(self, text: str | None, client: _Client) -> str | None:
        if text is None:
            return "binary messages are not accepted"
        if len(text) > MAX_MESSAGE:
            return f"message longer than {MAX_MESSAGE} characters"
        try:
            data = json.loads(text, parse_constant=_no_constants)
        except ValueError:
            return "not JSON"
        if not isinstance(data, dict):
            return "a message is a JSON object"
        kind = data.get("type")
        # a watching page may STOP (pressed or typed) and take over; the rest is refused before any allowance
        watching = self.hello["pad"] and self.driver is not None and self.driver is not client
        if watching and ((kind == "instruction" and not _is_stop(data.get("text")))
                         or (kind == "event" and data.get("name") != "stop")):
            return "another page drives the arm: from this one only STOP (or take the pad over)"
        allowance = self._allowance(client)  # STOP, pressed or typed, never waits for one
        if kind == "instruction" and not _is_stop(data.get("text")) and not allowance.instructions.take():
            return f"too many instructions: at most {INSTRUCTIONS_PER_S:g} a second"
        if (kind == "take_over" or (kind == "event" and data.get("name") != "stop")) and not allowance.events.take():
            return f"too many button presses: at most {EVENTS_PER_S:g} a second (STOP always works)"
        if kind == "take_over":
            if not self.hello["pad"]:
                return "this session's input is not the page's pad: there is nothing to take over"
            if self.driver is not client:
                log.info("web page: the pad is taken over by a page from %s", client.address)
                self._drive(client)
            return None
        if kind == "event" and self.hello["pad"] and data.get("name") != "stop":
            # the pad is the session's input: the driving page's buttons are its person's device, pressed in the
            # pad's own frames (a real arm's reset needs that)
            if data.get("name") in PAD_BUTTONS:
                if self.driver is None:
                    self._drive(client)
                with self.pad_lock:
                    self.pad_presses.add(str(data["name"]))
                return None
        if kind == "pad" and self.hello["pad"]:
            if self.driver is None:  # the first page to send a position drives the pad
                self._drive(client)
            elif watching:  # another page drives it: this one watches, until its person asks
                self._tell(client)
                return None
        try:
            return self.on_message(data)
        except Exception as exc:  # the session's answer to a bad message is a refusal, never a crash
            return f"{type(exc).__name__}: {exc}"

    def _allowance(self, client: _Client) -> _Allowance:
        allowance = self.allowances.get(client.address)
        if allowance is None:
            if len(self.allowances) >= MAX_CLIENTS_KEPT:  # forget only those with nothing left to hold against
                for address in [a for a, kept in self.allowances.items()
                                if kept.instructions.full and kept.events.full]:
                    del self.allowances[address]
            allowance = self.allowances[client.address] = _Allowance()
        return allowance

    def _drive(self, client: _Client | None) -> None:
        """Make ``client`` (None: nobody) the page that drives the pad, and tell every page. The old driver's
        last position is dropped, so the arm never moves on a position its new driver did not send."""
        self.driver = client
        self.set_pad((0.0, 0.0), None)
        self.take_presses()  # nor on a button its new driver did not press
        for each in self.clients:
            self._tell(each)

    def _tell(self, client: _Client) -> None:
        """Tell one page whether it drives the pad (``yours``) and, if not, whether another page does."""
        message = {"type": "driver", "yours": self.driver is client, "free": self.driver is None}
        if client.told != message:
            client.told = message
            client.messages.append(message)
            client.wake.set()

    @staticmethod
    async def _send(websocket: Any, client: _Client) -> None:
        with contextlib.suppress(Exception):  # a page that went away: its receiver ends the connection
            while True:
                await client.wake.wait()
                client.wake.clear()
                while client.messages:
                    await websocket.send_text(json.dumps(client.messages.popleft()))
                if client.status is not None:
                    status, client.status = client.status, None
                    await websocket.send_text(json.dumps(status))
                if client.frame is not None:
                    frame, client.frame = client.frame, None
                    await websocket.send_bytes(frame)

    # -- called from the display's thread -------------------------------------------------------------------
    def _later(self, fn: Callable[..., None], *args: Any) -> None:
        if self._loop is not None and not self._loop.is_closed():
            with contextlib.suppress(RuntimeError):  # the server is shutting down
                self._loop.call_soon_threadsafe(fn, *args)

    def publish(self, message: dict) -> None:
        """An event for every open page (and for pages that join later, in the order last published: a page
        opened late shows the newest notice, not a warning from long before it)."""
        with self.last_lock:
            self.last.pop(message["type"], None)
            self.last[message["type"]] = message
        self._later(self._deliver, "messages", message)

    def publish_status(self, status: dict) -> None:
        with self.last_lock:
            self.last["status"] = status
        self._later(self._deliver, "status", status)

    def publish_frame(self, jpeg: bytes) -> None:
        self._later(self._deliver, "frame", jpeg)

    def _deliver(self, slot: str, value: Any) -> None:
        for client in self.clients:
            if slot == "messages":
                client.messages.append(value)
            else:
                setattr(client, slot, value)
            client.wake.set()

    def enable_pad(self) -> None:
        """The session's input is this page's pad: pages show it (and send it) from now on."""
        self.hello = {**self.hello, "pad": True}
        self._later(self._deliver, "messages", self.hello)

    def set_pad(self, axes: tuple[float, ...], t: float | None, enable: bool = False) -> None:
        """The driving page's newest position (``t``: its perf_counter; None: no position), and whether its
        hold-to-move control was held as it was sent."""
        with self.pad_lock:
            self.pad_axes, self.pad_t, self.pad_enable = axes, t, enable

    def take_presses(self) -> frozenset[str]:
        """The driving page's button presses since the last call (the loop's thread: the pad's frame)."""
        with self.pad_lock:
            presses, self.pad_presses = frozenset(self.pad_presses), set()
        return presses

    def pad(self) -> tuple[tuple[float, ...], float | None, bool]:
        """The pad's axes, when they were sent (None: never), and whether enable was held (the loop's thread)."""
        with self.pad_lock:
            return self.pad_axes, self.pad_t, self.pad_enable

    # -- life ----------------------------------------------------------------------------------------------
    def start(self, timeout: float = 15.0) -> None:
        """Bind (a port in use is a clear error), serve in a background thread, and wait until it answers."""
        import uvicorn

        family = socket.AF_INET6 if ":" in self.host else socket.AF_INET
        sock = socket.socket(family, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((self.host, self.port))
        except OSError as exc:
            sock.close()
            raise LilaError(f"ui: cannot serve the page on {self.host}:{self.port}: {exc.strerror or exc}; "
                            "choose another with --set ui.port=N (0 picks a free one)") from None
        self.port = sock.getsockname()[1]
        tls: dict[str, str] = {}
        if self.tls is not None:
            try:  # a wrong file is said here, not as a server thread that never answers
                ssl.create_default_context(ssl.Purpose.CLIENT_AUTH).load_cert_chain(*self.tls)
            except (OSError, ssl.SSLError) as exc:
                sock.close()
                raise LilaError(f"ui: cannot serve the page over TLS with ui.tls_cert={self.tls[0]} and "
                                f"ui.tls_key={self.tls[1]}: {exc}") from None
            tls = {"ssl_certfile": self.tls[0], "ssl_keyfile": self.tls[1]}
        # proxy_headers off: the client's address is the socket's, never an X-Forwarded-For a client wrote itself
        # (uvicorn trusts it from loopback by default), so a client cannot give itself a fresh allowance
        config = uvicorn.Config(self._app(), log_level="warning", access_log=False, lifespan="on", proxy_headers=False,
                                ws="websockets-sansio", timeout_graceful_shutdown=1, ws_max_size=MAX_MESSAGE * 4,
                                **tls)  # type: ignore[arg-type]
        self._server = uvicorn.Server(config)
        self._thread = threading.Thread(target=self._server.run, kwargs={"sockets": [sock]}, name="lila-web",
                                        daemon=True)
        self._thread.start()
        deadline = time.monotonic() + timeout
        while not (self._ready.is_set() and self._server.started):  # listening, with its event loop known
            if time.monotonic() > deadline or not self._thread.is_alive():
                self._server.should_exit = True
                raise LilaError(f"ui: the page's server did not start within {timeout:.0f} s")
            time.sleep(0.01)

    def close(self, timeout: float = 3.0) -> None:
        if self._server is not None:
            self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout)
