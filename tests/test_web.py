"""The web display's server without a browser: the token gate on pages and WebSockets, what the page may send
(and what it is refused), the allowances kept per client across reconnects, the one page that drives the pad,
the pad's stale-input rule and its dead-man switch, TLS, and a clear error for a port in use."""
from __future__ import annotations

import asyncio
import http.client
import json
import shutil
import socket
import ssl
import subprocess
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest
import websockets
from conftest import http_status, read_steps
from lila_web import server
from lila_web.display import WebConfig, WebDisplay
from lila_web.pad import PadConfig, WebPad
from lila_web.server import EVENT_BURST, INSTRUCTION_BURST, is_loopback
from websockets.sync.client import connect

from lila_core import LilaError, setups
from lila_core.plugins import PluginManager
from lila_core.runner import run_session

TOKEN = "sesame-street-1"


class Session:
    """What a display is given, recording what it is asked to do (the loop is not needed here)."""

    controls: list = []
    tasks: list = []
    has_grounding = True
    require_enable = False
    reconnect = "plug it back in"

    def __init__(self) -> None:
        self.instructions: list[str] = []
        self.events: list[str] = []

    def submit_instruction(self, text: str) -> None:
        if not text.strip():
            raise ValueError("an instruction is a non-empty text")
        self.instructions.append(text)

    def send_event(self, name: str) -> None:
        self.events.append(name)


@pytest.fixture
def page():
    display, session = WebDisplay(WebConfig(port=0, token="sesame-street-1")), Session()
    display.start(session)
    yield display, session
    display.close()


def _talk(port: int, token: str | None, messages: list, wait_s: float = 0.5) -> list[dict]:
    """Send raw messages on the page's WebSocket; return the JSON messages received."""
    async def go() -> list[dict]:
        query = f"?token={token}" if token else ""
        async with websockets.connect(f"ws://127.0.0.1:{port}/ws{query}") as ws:
            for m in messages:
                await ws.send(m)
            got, end = [], time.monotonic() + wait_s
            while time.monotonic() < end:
                try:
                    m = await asyncio.wait_for(ws.recv(), end - time.monotonic())
                except asyncio.TimeoutError:
                    break
                if isinstance(m, str):
                    got.append(json.loads(m))
            return got
    return asyncio.run(go())


def test_every_request_and_websocket_needs_the_token(page):
    display, _ = page
    port = display.page.port
    base = f"http://127.0.0.1:{port}/"
    assert http_status(base) == 401 and http_status(base + "?token=wrong-one-99") == 401
    assert http_status(base, {"Authorization": "Bearer wrong-one-99"}) == 401
    assert http_status(base + "?token=sesame-street-1") == 200
    assert http_status(base, {"Authorization": "Bearer sesame-street-1"}) == 200
    with pytest.raises(websockets.exceptions.InvalidStatus) as refused:
        _talk(port, "wrong-one-99", [])
    assert refused.value.response.status_code == 401
    assert _talk(port, "sesame-street-1", [])[0] == {"type": "hello", "pad": False, "enable": False}


def test_the_page_may_send_instructions_and_core_events_only(page):
    display, session = page
    answers = _talk(display.page.port, "sesame-street-1", [
        json.dumps({"type": "instruction", "text": "put the banana in the basket"}),
        json.dumps({"type": "event", "name": "stop"}),
        json.dumps({"type": "event", "name": "self-destruct"}),
        json.dumps({"type": "instruction", "text": "   "}),
        json.dumps({"type": "run", "code": "import os"}),
        '{"type": "pad", "axes": [NaN, 0]}',
        json.dumps({"type": "pad", "axes": [3, 0]}),
        json.dumps({"type": "pad", "axes": [0, 0], "enable": "yes"}),
        json.dumps({"type": "event", "name": "enable"}),
        json.dumps(["event", "stop"]),
        "not json at all",
        json.dumps({"type": "instruction", "text": "x" * 5000}),
        b"\x00\x01binary",
    ])
    assert session.instructions == ["put the banana in the basket"] and session.events == ["stop"]
    reasons = [m["reason"] for m in answers if m["type"] == "refused"]
    assert reasons == ["unknown event 'self-destruct'", "ValueError: an instruction is a non-empty text",
                       "unknown message type 'run'", "not JSON", "pad axes must be two numbers in [-1, 1]",
                       "pad enable must be true or false",
                       "'enable' is not a button: the dead-man switch is the input device's own (with the page's "
                       "pad, hold its Hold-to-move control)",
                       "a message is a JSON object", "not JSON", "message longer than 2048 characters",
                       "binary messages are not accepted"]


def test_the_pad_is_an_input_whose_silence_stops_the_arm(page):
    display, _ = page
    pad = WebPad(PadConfig(fresh_s=0.5))
    pad.from_display(display.for_device())  # as the session hands it the page it serves
    pad.open()
    assert pad.read() is None  # nothing sent yet: no data, which the loop treats as stale input

    async def hold() -> None:
        async with websockets.connect(f"ws://127.0.0.1:{display.page.port}/ws?token=sesame-street-1") as ws:
            assert json.loads(await ws.recv())["pad"] is True  # the page is told to show its pad
            await ws.send(json.dumps({"type": "pad", "axes": [0.25, -1]}))
            frame = None
            for _ in range(100):  # until the server's thread has handed it over (a busy machine is slow)
                await asyncio.sleep(0.02)
                if (frame := pad.read()) is not None:
                    break
            assert frame is not None and frame.axes == (0.25, -1.0) and pad.connected
            assert pad.read() == frame  # a held position is returned on every read while fresh
            await asyncio.sleep(0.8)
            assert pad.read() is None  # the page went quiet for longer than fresh_s: no data
    asyncio.run(hold())
    time.sleep(0.1)
    assert not pad.connected  # no page open: the loop logs input_disconnected
    pad.close()


def test_the_pad_needs_the_page():
    with pytest.raises(LilaError, match="run with --ui web"):
        WebPad(PadConfig()).open()


def test_beyond_loopback_a_token_is_generated_and_required_and_no_tls_is_warned_of(caplog):
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.20")
    _a_token_is_generated_and_required(WebConfig(host="0.0.0.0", port=0))
    warned = [r.getMessage() for r in caplog.records if r.name == "lila.web" and r.levelname == "WARNING"]
    assert any("0.0.0.0 is reachable from other machines and the page is served without TLS" in m and
               "ui.tls_cert and ui.tls_key" in m for m in warned), warned


def _a_token_is_generated_and_required(config: WebConfig) -> None:
    display = WebDisplay(config)
    display.start(Session())
    try:
        token = display.page.token
        assert token and len(token) >= 20 and display.page.url.endswith(f"?token={token}")
        base = f"http://127.0.0.1:{display.page.port}/"
        assert http_status(base) == 401 and http_status(f"{base}?token={token}") == 200
    finally:
        display.close()


def test_a_port_in_use_is_a_clear_error():
    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen()
    try:
        display = WebDisplay(WebConfig(port=taken.getsockname()[1]))
        with pytest.raises(LilaError, match=r"cannot serve the page on 127\.0\.0\.1:\d+: .*--set ui\.port"):
            display.start(Session())
    finally:
        taken.close()


def _socket_status(url: str, **kwargs) -> int:  # type: ignore[no-untyped-def]
    """The HTTP status of a WebSocket handshake (101 when it is accepted)."""
    async def go() -> int:
        try:
            async with websockets.connect(url, **kwargs):
                return 101
        except websockets.exceptions.InvalidStatus as exc:
            return exc.response.status_code
    return asyncio.run(go())


def test_another_web_page_cannot_open_the_socket_even_with_the_token(page):
    display, _ = page
    port = display.page.port
    ws = f"ws://127.0.0.1:{port}/ws?token=sesame-street-1"
    assert _socket_status(ws, origin=f"http://127.0.0.1:{port}") == 101  # the page's own origin
    assert _socket_status(ws, origin=f"http://localhost:{port}") == 403  # another origin: the Host asked is 127.0.0.1
    assert _socket_status(ws, origin="http://evil.example") == 403
    assert _socket_status(ws, origin=f"http://127.0.0.1:{port + 1}") == 403  # another port is another site
    assert _socket_status(f"ws://localhost:{port}/ws?token=sesame-street-1", origin=f"http://localhost:{port}") == 101


def test_a_rebinding_host_is_refused(page, caplog):
    display, _ = page
    port = display.page.port
    base = f"http://127.0.0.1:{port}/?token=sesame-street-1"
    assert http_status(base) == 200 and http_status(base, {"Host": f"localhost:{port}"}) == 200
    assert http_status(base, {"Host": f"attacker.example:{port}"}) == 403
    assert http_status(base, {"Host": f"10.1.2.3:{port}"}) == 403  # bound to 127.0.0.1: no other address
    # a WebSocket handshake under the rebinding name (one Host header, as a browser sends it)
    with socket.create_connection(("127.0.0.1", port), timeout=5) as raw:
        raw.sendall(f"GET /ws?token=sesame-street-1 HTTP/1.1\r\nHost: attacker.example:{port}\r\n"
                    f"Origin: http://attacker.example:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                    "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n".encode())
        assert raw.recv(200).split(b"\r\n")[0] == b"HTTP/1.1 403 Forbidden"
    refusals = [r.getMessage() for r in caplog.records if r.name == "lila.web"]
    assert any("attacker.example" in m and "DNS rebinding" in m for m in refusals)
    assert not any("sesame-street-1" in m for m in refusals)  # the token never reaches a log line


def test_allowed_hosts_and_origins_are_the_setup_s_to_add():
    display = WebDisplay(WebConfig(port=0, token="sesame-street-1", allow_hosts=["arm.lab.example"],
                                   allow_origins=["https://lab.example"]))
    display.start(Session())
    try:
        port = display.page.port
        assert http_status(f"http://127.0.0.1:{port}/?token=sesame-street-1",
                           {"Host": f"arm.lab.example:{port}"}) == 200
        assert _socket_status(f"ws://127.0.0.1:{port}/ws?token=sesame-street-1", origin="https://lab.example") == 101
    finally:
        display.close()


def test_loopback_needs_a_token_too_unless_it_is_turned_off(caplog):
    _a_token_is_generated_and_required(WebConfig(port=0))
    assert "without TLS" not in caplog.text  # loopback never leaves the machine
    caplog.clear()
    display = WebDisplay(WebConfig(port=0, token="none"))
    display.start(Session())
    try:
        assert display.page.token is None
        assert http_status(f"http://127.0.0.1:{display.page.port}/") == 200
        assert "ui.token is 'none'" in caplog.text
        assert _socket_status(f"ws://127.0.0.1:{display.page.port}/ws", origin="http://evil.example") == 403
    finally:
        display.close()
    with pytest.raises(ValueError, match="allowed on loopback only"):
        WebConfig(host="0.0.0.0", token="none")
    with pytest.raises(ValueError, match="at least 8 characters"):
        WebConfig(token="short")


def test_a_flood_of_instructions_is_cut(page):
    display, session = page
    answers = _talk(display.page.port, "sesame-street-1",
                    [json.dumps({"type": "instruction", "text": f"put the banana in the basket {i}"})
                     for i in range(50)], wait_s=1.0)
    reasons = [m["reason"] for m in answers if m["type"] == "refused"]
    assert 2 <= len(session.instructions) <= 4  # the burst, and what refilled while they arrived
    assert len(reasons) == 50 - len(session.instructions)
    assert set(reasons) == {"too many instructions: at most 2 a second"}
    _talk(display.page.port, "sesame-street-1", [json.dumps({"type": "instruction", "text": t})
                                                 for t in ("put the bowl on the tray",) * 3 + ("stop!",)])
    assert session.instructions[-1] == "stop!"  # a typed STOP is never rate-limited
    time.sleep(0.6)
    assert len(_talk(display.page.port, "sesame-street-1", [json.dumps(
        {"type": "instruction", "text": "put the bowl on the tray"})], wait_s=0.2)) >= 1
    assert session.instructions[-1] == "put the bowl on the tray"  # the allowance refills with time


def test_a_page_that_joins_later_sees_the_current_notice_not_its_history(page):
    display, _ = page
    display.event("notice", {"message": "loading the language model; the session starts in a few seconds"})
    display.event("notice", {"message": "the language model is ready: say what the arm should do"})
    time.sleep(0.2)
    port = display.page.port
    notices = [m["message"] for m in _talk(port, "sesame-street-1", []) if m["type"] == "notice"]
    assert notices == ["the language model is ready: say what the arm should do"]


def test_a_page_that_joins_later_gets_the_newest_message_last(page):
    """A newcomer's page, opened after a close on nothing, showed a warning from minutes before instead: a late
    page gets the last message of each kind in the order they were last sent, so the newest is the one shown."""
    display, _ = page
    display.event("notice", {"message": "loading the language model; the session starts in a few seconds"})
    display.event("warning", {"message": "control loop is falling behind: a step took 103.9 ms at 20 Hz"})
    display.event("notice", {"message": "the gripper closed on nothing: open it and try again"})
    time.sleep(0.2)
    shown = [m for m in _talk(display.page.port, "sesame-street-1", []) if m["type"] in ("notice", "warning")]
    assert [m["type"] for m in shown] == ["warning", "notice"], shown
    assert shown[-1]["message"] == "the gripper closed on nothing: open it and try again"


def test_a_missed_grasp_s_notice_ends_when_the_gripper_opens_and_the_speed_key_shows(page):
    """The page's notice of a grasp that closed on nothing is taken down once the gripper opens (a newcomer saw
    it stay up through the next try), and a device's speed key (the keyboard's f) shows in its state."""
    display, _ = page
    port = display.page.port
    base = {"mode": None, "safety": [], "cmd_safe": [0.0] * 7, "axes": [0.0, 0.0], "progress": {}}
    display.step({**base, "t": 0.0, "gripper": False, "gripper_width": 0.08, "events": []})
    for k in range(1, 30):  # closed on nothing for 1.4 s
        display.step({**base, "t": k * 0.05, "gripper": True, "gripper_width": 0.0, "events": []})
    def seen() -> tuple[list[str], list[dict]]:  # what a page joining now is sent: the notice, the status
        got = _talk(port, "sesame-street-1", [])
        return [m["message"] for m in got if m["type"] == "notice"], [m for m in got if m["type"] == "status"]

    notices, status = seen()
    assert len(notices) == 1 and "closed on nothing" in notices[0] and status[-1]["speed"] is None
    display.step({**base, "t": 1.5, "gripper": False, "gripper_width": 0.08, "events": ["gripper", "speed:slow"]})
    time.sleep(0.2)
    notices, status = seen()
    assert notices == [""] and status[-1]["speed"] == "slow"  # the page takes down only that notice


def _flood(port: int, messages: list[dict], headers: dict | None = None) -> list[str]:
    """Send ``messages`` on a new connection; return the reasons of those refused, once every one was handled
    (one connection's messages are handled in order: the refusal of a last unknown one marks the end)."""
    with connect(f"ws://127.0.0.1:{port}/ws?token={TOKEN}", additional_headers=headers) as ws:
        for m in [*messages, {"type": "end-of-flood"}]:
            ws.send(json.dumps(m))
        reasons: list[str] = []
        while True:
            got = ws.recv(timeout=10)
            if isinstance(got, str) and (m := json.loads(got))["type"] == "refused":
                if m["reason"] == "unknown message type 'end-of-flood'":
                    return reasons
                reasons.append(m["reason"])


def test_the_allowances_hold_per_client_across_reconnects(page, monkeypatch):
    """A page (or a script with its link) that reconnects gets no new allowance: they are kept per client
    address. Events but STOP are rate-limited like instructions; STOP, pressed or typed, never is."""
    display, session = page
    port = display.page.port
    monkeypatch.setattr(server, "_clock", lambda: 1000.0)  # no refill: exactly one burst for the client
    for k in range(3):  # one client, three connections one after another, each claiming another address
        _flood(port, [{"type": "instruction", "text": "put the bowl on the tray"}] * 5,
               headers={"X-Forwarded-For": f"10.9.9.{k}"})
    # one allowance for the three (a fresh one per connection, or per claimed address, would let 3 x 2 through)
    assert len(session.instructions) == INSTRUCTION_BURST, session.instructions

    refused = [_flood(port, [{"type": "event", "name": n} for n in ("gripper", "mode", "reset") * 2] +
                      [{"type": "event", "name": "stop"}] * 3) for _ in range(3)]
    pressed = [e for e in session.events if e != "stop"]
    assert len(pressed) == EVENT_BURST, pressed
    assert set(sum(refused, [])) == {"too many button presses: at most 4 a second (STOP always works)"}
    assert len(sum(refused, [])) == 3 * 6 - len(pressed)
    assert session.events.count("stop") == 9  # every STOP, the allowance long spent
    assert _flood(port, [{"type": "instruction", "text": "stop!"}]) == []  # a typed STOP too
    assert session.instructions[-1] == "stop!"


def _until(ws, kind: str) -> dict:  # type: ignore[no-untyped-def]
    """The next JSON message of type ``kind`` on a sync WebSocket."""
    while True:
        got = ws.recv(timeout=10)
        if isinstance(got, str) and (m := json.loads(got))["type"] == kind:
            return m


def _eventually(check, timeout: float = 5.0) -> bool:  # type: ignore[no-untyped-def]
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if check():
            return True
        time.sleep(0.01)
    return False


def test_one_page_drives_the_pad_the_others_watch_until_they_take_over(page):
    display, session = page
    pad = WebPad(PadConfig(fresh_s=1.0))
    pad.from_display(display.for_device())
    pad.open()

    def axes() -> tuple[float, ...] | None:
        frame = pad.read()
        return None if frame is None else frame.axes

    url = f"ws://127.0.0.1:{display.page.port}/ws?token={TOKEN}"
    with connect(url) as a, connect(url) as b:
        assert _until(a, "driver") == _until(b, "driver") == {"type": "driver", "yours": False, "free": True}
        a.send(json.dumps({"type": "pad", "axes": [0.5, 0]}))  # the first to send a position drives
        assert _until(a, "driver")["yours"] is True
        assert _until(b, "driver") == {"type": "driver", "yours": False, "free": False}  # told it watches
        assert _eventually(lambda: axes() == (0.5, 0.0))
        b.send(json.dumps({"type": "pad", "axes": [-1, 0]}))
        b.send(json.dumps({"type": "event", "name": "stop"}))
        assert _eventually(lambda: session.events == ["stop"])  # a watcher may always STOP ...
        assert axes() == (0.5, 0.0)  # ... but its pad moves nothing
        before = list(session.instructions)
        for message in ({"type": "event", "name": "reset"}, {"type": "event", "name": "gripper"},
                        {"type": "instruction", "text": "pour the cup into the bowl"}):  # nor press the others
            b.send(json.dumps(message))  # nor change the instruction under the driver's stick
            assert "another page drives the arm" in _until(b, "refused")["reason"]
        assert session.instructions == before
        b.send(json.dumps({"type": "take_over"}))  # until its person asks
        assert _until(b, "driver")["yours"] is True
        assert _until(a, "driver") == {"type": "driver", "yours": False, "free": False}
        assert pad.read() is None  # the old driver's last position is dropped, never used for the new one
        b.send(json.dumps({"type": "event", "name": "reset"}))  # with no fresh position: dropped, not input
        time.sleep(0.2)
        assert pad.read() is None
        b.send(json.dumps({"type": "pad", "axes": [0, 0]}))
        b.send(json.dumps({"type": "event", "name": "reset"}))  # the driver's buttons are the pad's own events
        assert _eventually(lambda: (f := pad.read()) is not None and f.events == {"reset"})
        assert "reset" not in session.events  # not a display's reset (a real arm refuses those)
        a.send(json.dumps({"type": "pad", "axes": [0.5, 0]}))
        b.send(json.dumps({"type": "pad", "axes": [-1, 0.25]}))
        assert _eventually(lambda: axes() == (-1.0, 0.25))
        a.send(json.dumps({"type": "pad", "axes": [0.5, 0]}))
        time.sleep(0.2)
        assert axes() == (-1.0, 0.25)
        b.close()  # the driver leaves: the pad is free, and the next page to send a position drives it
        assert _until(a, "driver") == {"type": "driver", "yours": False, "free": True}
        a.send(json.dumps({"type": "pad", "axes": [0.5, 0]}))
        assert _until(a, "driver")["yours"] is True and _eventually(lambda: axes() == (0.5, 0.0))
    pad.close()


def test_with_require_enable_the_pad_s_frames_carry_enable_only_while_held(tmp_path):
    """A real session (cross2d, the page's pad, ``safety.require_enable``): the page is told to show its
    hold-to-move control; the arm moves only while the positions say it is held, and a display's ``enable``
    event is refused (the dead-man switch is the device's own)."""
    said: dict = {}

    port = _free_port()

    def operate() -> None:
        said["hello"] = {}
        deadline = time.monotonic() + 30
        while not said["hello"].get("pad") and time.monotonic() < deadline:  # the page serves; its pad in use
            try:
                with connect(f"ws://127.0.0.1:{port}/ws?token={TOKEN}") as ws:
                    said["hello"] = _until(ws, "hello")
            except OSError:
                time.sleep(0.05)
        with connect(f"ws://127.0.0.1:{port}/ws?token={TOKEN}") as ws:
            _until(ws, "hello")
            begun = time.monotonic()
            while (now := time.monotonic() - begun) < 2.0:
                ws.send(json.dumps({"type": "pad", "axes": [1.0, 0.0], "enable": now < 1.0}))
                if now >= 1.0 and "refused" not in said:
                    ws.send(json.dumps({"type": "event", "name": "enable"}))
                    said["refused"] = _until(ws, "refused")["reason"]
                time.sleep(0.05)

    data = {"robot": {"type": "cross2d", "scene": "cross"}, "input": {"type": "web"},
            "controller": {"type": "direct"}, "ui": {"type": "web", "port": port, "token": TOKEN},
            "safety": {"require_enable": True}, "session": {"duration_s": 2.6}, "log": {"dir": str(tmp_path / "s")}}
    operator = threading.Thread(target=operate, daemon=True)
    operator.start()
    _, folder = run_session(setups.build(data, PluginManager().registry))
    operator.join(5)
    assert said["hello"]["enable"] is True and said["hello"]["pad"] is True
    assert "dead-man switch is the input device's own" in said["refused"]
    steps = [r for r in read_steps(folder) if r["axes"] and not r.get("ramp")]  # the pad's fresh positions
    held = [i for i, r in enumerate(steps) if "enable" in r["events"]]
    released = [i for i, r in enumerate(steps) if "enable" not in r["events"]]
    assert len(held) >= 10 and len(released) >= 10 and max(held) < min(released)
    assert not any("not_enabled" in steps[i]["safety"] for i in held)
    assert all("not_enabled" in steps[i]["safety"] for i in released)
    assert steps[max(held)]["q"][0] > steps[min(held)]["q"][0] + 0.1  # held: it moved
    # released (or "enabled" by a display), it holds: from the step after the last held command on, never moves
    assert len({tuple(steps[i]["q"]) for i in released[1:]}) == 1


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _certificate(folder: Path) -> tuple[Path, Path]:
    """A self-signed certificate for 127.0.0.1 and localhost, made with the openssl command."""
    openssl = shutil.which("openssl")
    if openssl is None:
        pytest.skip("the openssl command is not installed (Debian: apt-get install openssl)")
    cert, key = folder / "cert.pem", folder / "key.pem"
    subprocess.run([openssl, "req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes",
                    "-days", "1", "-subj", "/CN=127.0.0.1", "-addext", "subjectAltName=IP:127.0.0.1,DNS:localhost",
                    "-keyout", str(key), "-out", str(cert)], check=True, capture_output=True, timeout=60)
    return cert, key


def test_with_a_certificate_the_page_is_served_over_tls(tmp_path, caplog):
    cert, key = _certificate(tmp_path)
    display = WebDisplay(WebConfig(host="0.0.0.0", port=0, token=TOKEN, tls_cert=cert, tls_key=key))
    display.start(Session())
    try:
        port = display.page.port
        assert display.page.url == f"https://0.0.0.0:{port}/?token={TOKEN}"
        trusted = ssl.create_default_context(cafile=str(cert))  # a client that trusts this certificate only
        with urllib.request.urlopen(f"https://127.0.0.1:{port}/?token={TOKEN}", context=trusted, timeout=10) as r:
            assert r.status == 200 and b"operator's page" in r.read()
        with pytest.raises(urllib.error.URLError, match="CERTIFICATE_VERIFY_FAILED"):  # it is the one given
            urllib.request.urlopen(f"https://127.0.0.1:{port}/?token={TOKEN}", timeout=10)
        with pytest.raises((OSError, http.client.HTTPException)):  # no page in clear text
            urllib.request.urlopen(f"http://127.0.0.1:{port}/?token={TOKEN}", timeout=10)
        with connect(f"wss://127.0.0.1:{port}/ws?token={TOKEN}", ssl=trusted, origin=f"https://127.0.0.1:{port}") as ws:
            assert _until(ws, "hello")["type"] == "hello"
            ws.send(json.dumps({"type": "event", "name": "stop"}))
            time.sleep(0.2)
        with pytest.raises(websockets.exceptions.InvalidStatus):  # the token still gates it
            connect(f"wss://127.0.0.1:{port}/ws?token=wrong-one-99", ssl=trusted)
    finally:
        display.close()
    assert "without TLS" not in caplog.text


def test_tls_needs_a_certificate_and_its_key_that_load(tmp_path):
    cert, key = _certificate(tmp_path)
    with pytest.raises(ValueError, match="tls_cert and tls_key go together"):
        WebConfig(tls_cert=cert)
    with pytest.raises(ValueError, match="does not point to a file"):
        WebConfig(tls_cert=tmp_path / "missing.pem", tls_key=key)
    bad = tmp_path / "bad.pem"
    bad.write_text("not a certificate\n")
    display = WebDisplay(WebConfig(port=0, tls_cert=bad, tls_key=key))
    with pytest.raises(LilaError, match=r"cannot serve the page over TLS with ui\.tls_cert=.*bad\.pem"):
        display.start(Session())
