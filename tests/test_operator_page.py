"""The operator's page in a real browser: headless Chromium (Debian's chromium + chromium-driver) driven by
Selenium against a real `lila-run --robot panda-bullet --input web --ui web` session.

The page loads with its token and shows camera frames; the pad held with the arrow keys moves the arm; an
instruction typed there is grounded and logged in steps.jsonl; STOP latches `stop`; a wrong token is refused.
axe-core (WCAG 2.0/2.1 A and AA, best practice) finds nothing serious or critical on the live page, and every
control is reached and worked from the keyboard alone, in the order a switch user steps through them. With the
page's own server in this process: one page drives the pad while another watches and takes over, the
hold-to-move control (the dead-man switch), and a warning that never hides the session's notice.
Set LILA_SCREENSHOT=path.png to keep a screenshot of the page (docs/operator-page.md's picture).
"""
from __future__ import annotations

import contextlib
import http.server
import json
import os
import re
import shutil
import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import BIN, http_status, read_steps

from lila_core.cli.common import EXIT_INTERRUPTED
from lila_core.display import completed

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
DRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
TOKEN = "page-test-token-42"

pytestmark = pytest.mark.slow


def _browser(tmp_path: Path):  # type: ignore[no-untyped-def]
    if not (os.path.exists(CHROMIUM) and os.path.exists(DRIVER)):
        pytest.skip("headless Chromium is not installed (Debian: apt-get install chromium chromium-driver)")
    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is not installed (pip install -e .[dev])")
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--window-size=1280,1000", f"--user-data-dir={tmp_path / 'chromium'}"):
        options.add_argument(flag)
    return webdriver.Chrome(service=Service(executable_path=DRIVER), options=options)


class Session:
    """A real session in a subprocess; its stderr is collected as it comes."""

    def __init__(self, log: Path):
        self.log = log
        self.proc = subprocess.Popen(
            [str(BIN / "lila-run"), "--robot", "panda-bullet", "--input", "web", "--set", "ui.port=0",
             "--set", f"ui.token={TOKEN}", "--duration", "150", "--log", str(log), "--json"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.err: list[str] = []
        threading.Thread(target=self._collect, daemon=True).start()

    def _collect(self) -> None:
        for line in self.proc.stderr:  # type: ignore[union-attr]
            self.err.append(line)

    def link(self, timeout: float = 60) -> str:
        deadline = time.time() + timeout
        while time.time() < deadline:
            for line in self.err:
                if m := re.search(r"operator page: (http://\S+)", line):
                    return m.group(1)
            if self.proc.poll() is not None:
                break
            time.sleep(0.2)
        raise AssertionError("no link printed:\n" + "".join(self.err))

    def stop(self) -> dict:
        self.proc.send_signal(signal.SIGINT)  # Ctrl-C: the session ramps down and writes its summary
        out, _ = self.proc.communicate(timeout=60)
        assert self.proc.returncode == EXIT_INTERRUPTED, "".join(self.err)  # 130, as shells expect of Ctrl-C
        return json.loads(out)


@contextlib.contextmanager
def _foreign_site(socket_url: str):  # type: ignore[no-untyped-def]
    """Another web site on this machine (another port is another origin) whose page tries the session's socket
    and says in its title whether it opened."""
    page = (f"<!doctype html><title>trying</title><script>const s = new WebSocket({json.dumps(socket_url)});"
            "s.onopen = () => { document.title = 'opened'; };"
            "s.onerror = s.onclose = () => { if (document.title !== 'opened') document.title = 'refused'; };"
            "</script>").encode()

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self) -> None:  # noqa: N802
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.end_headers()
            self.wfile.write(page)

        def log_message(self, *args) -> None:  # type: ignore[no-untyped-def]
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/"
    finally:
        server.shutdown()


def test_the_operator_page_in_a_real_browser(tmp_path):
    browser = _browser(tmp_path)
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys
    from selenium.webdriver.support.ui import WebDriverWait

    session = Session(tmp_path / "session")
    try:
        link = session.link()
        assert link.startswith("http://127.0.0.1:") and f"?token={TOKEN}" in link
        base = link.split("?")[0]
        # the token gate: nothing without it, the page with it (query or bearer header)
        assert http_status(base) == 401 and http_status(base + "?token=wrong-token-000") == 401
        assert http_status(base, {"Authorization": f"Bearer {TOKEN}"}) == 200

        browser.get(base + "?token=wrong-token-000")
        assert "401 Unauthorized" in browser.find_element(By.TAG_NAME, "body").text
        browser.get(link)
        wait = WebDriverWait(browser, 60, poll_frequency=0.2)
        wait.until(lambda b: b.find_element(By.ID, "connection").text == "connected")
        wait.until(lambda b: int(b.find_element(By.ID, "camera").get_attribute("data-frames") or 0) >= 2)
        size = browser.execute_script("const c = document.getElementById('camera');"
                                      "return [c.naturalWidth, c.naturalHeight, c.clientWidth / c.clientHeight]")
        assert size[:2] == [640 + 480, 480]  # a real frame of the Panda's cameras, whole: angled, from above
        assert abs(size[2] - 1120 / 480) < 0.05  # shown in its own proportions
        assert browser.find_element(By.ID, "pad-section").is_displayed()  # --input web: the pad is shown

        # say what you want: refused with "did you mean" buttons, one of which is taken at a click ...
        box = browser.find_element(By.ID, "instruction")
        box.send_keys("make me a sandwich", Keys.ENTER)
        wait.until(lambda b: b.find_element(By.ID, "answer").text.startswith("Not sure"))
        offers = browser.find_elements(By.CSS_SELECTOR, "#alternatives button")
        assert offers and offers[0].get_attribute("aria-label").startswith("Did you mean: ")
        offer = offers[0].text.rstrip("?")
        offers[0].click()
        wait.until(lambda b: b.find_element(By.ID, "answer").text.startswith(f'Understood "{offer}"'))
        # ... and then grounded as typed, answered on the page
        box.clear()
        box.send_keys("put the banana in the basket", Keys.ENTER)
        wait.until(lambda b: b.find_element(By.ID, "answer").text.startswith('Understood "put the banana'))
        assert "pick-banana" in browser.find_element(By.ID, "answer").text

        # move with the pad from the keyboard alone: focus it, hold the up arrow
        pad = browser.find_element(By.ID, "pad")
        ActionChains(browser).move_to_element(pad).click().key_down(Keys.ARROW_UP).pause(1.5).key_up(
            Keys.ARROW_UP).perform()
        wait.until(lambda b: "moving" in b.find_element(By.ID, "safety").text
                   or b.find_element(By.ID, "safety").text == "ok")
        if path := os.environ.get("LILA_SCREENSHOT"):
            browser.execute_script("window.scrollTo(0, 0)")
            time.sleep(0.5)
            browser.save_screenshot(path)

        # one click on STOP latches stop; reset clears it; Esc from anywhere stops again
        browser.find_element(By.ID, "stop").click()
        wait.until(lambda b: "stopped (STOP)" in b.find_element(By.ID, "safety").text)
        assert browser.find_element(By.ID, "safety").get_attribute("aria-live") == "assertive"
        browser.find_element(By.ID, "reset").click()
        wait.until(lambda b: "STOP" not in b.find_element(By.ID, "safety").text)
        box.send_keys(Keys.ESCAPE)
        wait.until(lambda b: "stopped (STOP)" in b.find_element(By.ID, "safety").text)

        # another web page open in the same browser, with the token even, cannot open the session's socket;
        # a page reached under another name (DNS rebinding) is refused too
        # (in another tab, as a page the person has open beside the session's)
        page_tab = browser.current_window_handle
        with _foreign_site(link.replace("http://", "ws://").replace("/?", "/ws?")) as foreign:
            browser.switch_to.new_window("tab")
            browser.get(foreign)
            wait.until(lambda b: b.title in ("opened", "refused"))
            assert browser.title == "refused"
            browser.close()
        browser.switch_to.window(page_tab)
        port = int(base.rsplit(":", 1)[1].rstrip("/"))
        assert http_status(link, {"Host": f"rebind.attacker.example:{port}"}) == 403
        browser.refresh()  # the person's own page still works
        wait.until(lambda b: b.find_element(By.ID, "connection").text == "connected")
    finally:
        browser.quit()
        summary = session.stop()

    refusals = "".join(session.err)
    assert "Origin 'http://127.0.0.1:" in refusals and "another web page" in refusals
    assert "rebind.attacker.example" in refusals
    assert refusals.count(TOKEN) == 1  # the start link only
    saved = (tmp_path / "session" / "setup.yaml").read_text()
    assert "token: <set>" in saved
    assert not any(TOKEN in p.read_text(errors="ignore") for p in (tmp_path / "session").iterdir() if p.is_file())
    steps = read_steps(tmp_path / "session")
    grounded = [r for r in steps if r["exemplar"] == "put the banana in the basket" and r["accepted"]]
    assert grounded and grounded[0]["instruction"] == "put the banana in the basket"
    pushed = [r for r in steps if r["axes"] and r["axes"][1] == 1.0]
    assert pushed, "the pad's up arrow never reached the loop"
    moved = np.abs(np.asarray(pushed[-1]["q"]) - np.asarray(pushed[0]["q"])).max()
    assert moved > 0.01  # the bundled LILA model moved the arm from the page's pad
    stops = [i for i, r in enumerate(steps) if "stop" in r["events"]]
    assert len(stops) == 2 and "stop" in steps[stops[0]]["safety"]
    reset = next(i for i, r in enumerate(steps) if "reset" in r["events"] and i > stops[0])
    # latched until reset, however quickly the browser's two clicks follow each other (132 - 130 was seen)
    assert reset > stops[0] and all("stop" in r["safety"] for r in steps[stops[0]:reset])
    assert summary["ended_by"] == "interrupted" and summary["final_speed"] < 1e-2
    # after the browser closed, the pad's silence held the arm (stale input), it never moved on its own
    assert "stale_input" in steps[-1]["safety"] or "stop" in steps[-1]["safety"]


def test_keyboard_in_the_terminal_and_the_page_in_a_browser_window(tmp_path):
    """The issue's own session: `--input keyboard --ui web`. The keys move the arm from the terminal (a pty
    here), the instruction comes from the page (the terminal does not ask for one), and STOP from the page
    latches."""
    import asyncio
    import pty
    import select

    import websockets

    master, slave = pty.openpty()
    log = tmp_path / "session"
    proc = subprocess.Popen([str(BIN / "lila-run"), "--robot", "panda-bullet", "--input", "keyboard", "--ui", "web",
                             "--set", "ui.port=0", "--duration", "120", "--log", str(log)],
                            stdin=slave, stdout=slave, stderr=slave, close_fds=True)
    os.close(slave)
    seen = bytearray()

    def drain(until: str | None = None, timeout: float = 60.0) -> None:
        end = time.time() + timeout
        while time.time() < end and (until is None or until.encode() not in seen):
            if select.select([master], [], [], 0.1)[0]:
                try:
                    seen.extend(os.read(master, 65536))
                except OSError:
                    return
            if until is None:
                return

    async def operate(port: int, token: str) -> list[dict]:
        got: list[dict] = []
        async with websockets.connect(f"ws://127.0.0.1:{port}/ws?token={token}") as ws:
            async def until(check, timeout: float = 60.0) -> dict:  # type: ignore[no-untyped-def]
                end = time.monotonic() + timeout
                while time.monotonic() < end:
                    drain()
                    try:
                        m = await asyncio.wait_for(ws.recv(), 0.2)
                    except asyncio.TimeoutError:
                        continue
                    if isinstance(m, str):
                        got.append(json.loads(m))
                        if check(got[-1]):
                            return got[-1]
                raise AssertionError(f"not seen; last: {got[-3:]}")

            await ws.send(json.dumps({"type": "instruction", "text": "put the banana in the basket"}))
            answer = await until(lambda m: m["type"] == "grounded")
            assert answer["accepted"] and answer["task"] == "pick-banana"
            for _ in range(30):  # a held arrow key, as a terminal's auto-repeat sends it
                os.write(master, b"\x1b[A")
                await asyncio.sleep(0.04)
                drain()
            await until(lambda m: m["type"] == "status" and m["moving"])
            await ws.send(json.dumps({"type": "event", "name": "stop"}))
            await until(lambda m: m["type"] == "status" and "stop" in m["safety"])
        return got

    try:
        link = rb"operator page: http://127\.0\.0\.1:(\d+)/\?token=([\w-]+)\s"
        end = time.time() + 60
        while time.time() < end and not re.search(link, bytes(seen)):
            drain()
        found = re.search(link, bytes(seen))
        assert found, bytes(seen).decode(errors="replace")  # a token on loopback too, generated for the session
        port, token = int(found.group(1)), found.group(2).decode()
        asyncio.run(operate(port, token))
        assert b"What should the arm do?" not in seen  # the page takes the instruction, the terminal does not ask
    finally:
        proc.send_signal(signal.SIGINT)
        end = time.time() + 60
        while proc.poll() is None and time.time() < end:
            drain()
        os.close(master)
    assert proc.returncode == EXIT_INTERRUPTED, bytes(seen).decode(errors="replace")[-2000:]
    steps = read_steps(log)
    assert any(r["exemplar"] == "put the banana in the basket" for r in steps)
    assert any(r["axes"] and r["axes"][1] > 0 for r in steps)  # the keys reached the loop
    stop = next(i for i, r in enumerate(steps) if "stop" in r["events"])
    assert all("stop" in r["safety"] for r in steps[stop:])


#: axe-core's rule sets the page is held to: WCAG 2.0 and 2.1, levels A and AA, and best practice
AXE_TAGS = ["wcag2a", "wcag2aa", "wcag21a", "wcag21aa", "best-practice"]
#: the order a switch user's Tab presses go through the page: STOP first, then what they do most
FOCUS_ORDER = ["stop", "reset", "gripper-button", "mode-button", "instruction", "send", "pad"]


def test_the_page_passes_axe_and_works_from_the_keyboard_alone(tmp_path):
    axe_module = pytest.importorskip("selenium_axe_python", reason="selenium-axe-python is not installed (dev extra)")
    browser = _browser(tmp_path)
    from selenium.common.exceptions import TimeoutException
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys
    from selenium.webdriver.support.ui import WebDriverWait

    session = Session(tmp_path / "session")
    try:
        browser.get(session.link())
        wait = WebDriverWait(browser, 60, poll_frequency=0.2)
        wait.until(lambda b: b.find_element(By.ID, "connection").text == "connected")
        wait.until(lambda b: int(b.find_element(By.ID, "camera").get_attribute("data-frames") or 0) >= 1)

        def focused() -> str:
            return browser.execute_script("const e = document.activeElement; return e.id || e.textContent;")

        # every control in order from the keyboard alone, as a switch user steps through the page
        order = []  # from the page as it loads: nothing focused yet
        for _ in FOCUS_ORDER:
            ActionChains(browser).send_keys(Keys.TAB).perform()
            order.append(focused())
        assert order == FOCUS_ORDER
        for _ in range(len(FOCUS_ORDER) - 1 - FOCUS_ORDER.index("instruction")):  # back to the instruction box
            ActionChains(browser).key_down(Keys.SHIFT).send_keys(Keys.TAB).key_up(Keys.SHIFT).perform()
        assert focused() == "instruction"
        ActionChains(browser).send_keys("make me a sandwich", Keys.ENTER).perform()
        wait.until(lambda b: b.find_elements(By.CSS_SELECTOR, "#alternatives button"))  # "did you mean" offers
        ActionChains(browser).send_keys(Keys.TAB, Keys.TAB).perform()  # Send, then the first offer
        offer = focused()
        assert offer.endswith("?")
        ActionChains(browser).send_keys(Keys.ENTER).perform()  # taken with the keyboard
        wait.until(lambda b: b.find_element(By.ID, "answer").text.startswith(f'Understood "{offer.rstrip("?")}"'))
        for key, button in ((Keys.SPACE, "gripper-button"), (Keys.ENTER, "mode-button")):
            browser.execute_script(f"document.getElementById('{button}').focus()")
            ActionChains(browser).send_keys(key).perform()  # buttons answer Space and Enter alike
        wait.until(lambda b: b.find_element(By.ID, "gripper").text == "closed")

        # axe-core on the live page, the "did you mean" row shown: no serious or critical finding
        box = browser.find_element(By.ID, "instruction")
        box.clear()
        box.send_keys("make me a sandwich", Keys.ENTER)
        try:
            wait.until(lambda b: b.find_element(By.ID, "answer").text.startswith("Not sure"))
        except TimeoutException:  # say what the page showed and what the session said (once seen in CI)
            raise AssertionError(f"the page's answer: {browser.find_element(By.ID, 'answer').text!r}; the "
                                 "session said:\n" + "".join(session.err[-40:])) from None
        axe = axe_module.Axe(browser)
        axe.inject()
        results = axe.run(options={"runOnly": {"type": "tag", "values": AXE_TAGS}})
        # axe 4.9 puts some findings under "needs review" (an aria-label on a div without a role, that later
        # versions call a violation): those count too
        found = results["violations"] + results["incomplete"]
        bad = [v for v in found if v["impact"] in ("serious", "critical")]
        assert not bad, axe.report(bad)
        assert len(results["passes"]) >= 30  # the rules really ran
    finally:
        browser.quit()
        session.stop()
    steps = read_steps(tmp_path / "session")
    assert any("gripper" in r["events"] for r in steps) and any("mode" in r["events"] for r in steps)


class _EnableSession:
    """What the web display is given, as in a session with ``safety.require_enable``."""

    controls = ["web pad: drag the pad on the page to move"]
    tasks: list = []
    has_grounding = False
    require_enable = True
    reconnect = "plug it back in"

    def __init__(self) -> None:
        self.events: list[str] = []

    def submit_instruction(self, text: str) -> None:
        raise AssertionError("no instruction is sent in this test")

    def send_event(self, name: str) -> None:
        self.events.append(name)


def test_one_pad_hold_to_move_and_the_notice_in_a_real_browser(tmp_path):
    """The page in Chromium against its real server (in this process, so the pad's frames can be read as the
    loop reads them): it drives the pad as the first page to send a position; its Hold-to-move control puts
    ``enable`` in the pad's frames only while held (the mouse, or Space on the pad); another page takes over and
    this one watches, can STOP, and takes the pad back with its button; a warning after the task's completion
    notice has a line of its own, and neither moves the camera. axe-core passes with the new controls shown."""
    axe_module = pytest.importorskip("selenium_axe_python", reason="selenium-axe-python is not installed (dev extra)")
    browser = _browser(tmp_path)
    from lila_web.display import WebConfig, WebDisplay
    from lila_web.pad import PadConfig, WebPad
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys
    from selenium.webdriver.support.ui import WebDriverWait
    from websockets.sync.client import connect

    display, session = WebDisplay(WebConfig(port=0, token=TOKEN)), _EnableSession()
    display.start(session)
    pad = WebPad(PadConfig(fresh_s=2.0))  # the other page's one position stays fresh while the browser acts
    pad.from_display(display.for_device())
    pad.open()
    sockets = contextlib.ExitStack()

    def frame(axes: tuple[float, float], events: frozenset = frozenset()) -> bool:
        got = pad.read()
        return got is not None and got.axes == axes and got.events == events

    def told(ws) -> dict:  # type: ignore[no-untyped-def]
        while (m := json.loads(ws.recv(timeout=10)))["type"] != "driver":
            pass
        return m

    try:
        browser.get(display.page.url)
        wait = WebDriverWait(browser, 30, poll_frequency=0.05)
        by_id = browser.find_element
        wait.until(lambda b: by_id(By.ID, "connection").text == "connected")
        enable = by_id(By.ID, "enable")
        assert enable.is_displayed() and by_id(By.ID, "enable-hint").is_displayed()
        wait.until(lambda b: frame((0.0, 0.0)))  # the first page to send a position drives; not held: no enable

        ActionChains(browser).click_and_hold(enable).perform()  # held with the mouse
        wait.until(lambda b: frame((0.0, 0.0), frozenset({"enable"})))
        assert enable.get_attribute("aria-pressed") == "true"
        ActionChains(browser).release(enable).perform()
        wait.until(lambda b: frame((0.0, 0.0)))
        browser.execute_script("document.getElementById('pad').focus()")  # Space on the pad, with an arrow
        ActionChains(browser).key_down(Keys.SPACE).key_down(Keys.ARROW_UP).perform()
        wait.until(lambda b: frame((0.0, 1.0), frozenset({"enable"})))
        ActionChains(browser).key_up(Keys.ARROW_UP).key_up(Keys.SPACE).perform()
        wait.until(lambda b: frame((0.0, 0.0)))

        # another page takes the pad: this one is told it watches; its STOP still works
        other = sockets.enter_context(connect(f"ws://127.0.0.1:{display.page.port}/ws?token={TOKEN}"))
        assert told(other) == {"type": "driver", "yours": False, "free": False}
        other.send(json.dumps({"type": "take_over"}))
        assert told(other)["yours"] is True
        wait.until(lambda b: by_id(By.ID, "take-over").is_displayed())
        assert by_id(By.ID, "driver").text.startswith("Another page is driving the arm: you are watching.")
        other.send(json.dumps({"type": "pad", "axes": [0.5, 0]}))
        wait.until(lambda b: frame((0.5, 0.0)))
        ActionChains(browser).click_and_hold(enable).pause(0.3).release(enable).perform()
        assert frame((0.5, 0.0))  # the watching page's pad and its hold-to-move move nothing
        by_id(By.ID, "stop").click()
        wait.until(lambda b: session.events == ["stop"])

        axe = axe_module.Axe(browser)  # the watcher's band, Take over and Hold to move shown
        axe.inject()
        results = axe.run(options={"runOnly": {"type": "tag", "values": AXE_TAGS}})
        bad = [v for v in results["violations"] + results["incomplete"] if v["impact"] in ("serious", "critical")]
        assert not bad, axe.report(bad)

        by_id(By.ID, "take-over").click()  # its person asks: the pad is this page's again
        wait.until(lambda b: not by_id(By.ID, "take-over").is_displayed())
        assert told(other) == {"type": "driver", "yours": False, "free": False}
        wait.until(lambda b: frame((0.0, 0.0)))

        # the task's completion stays in view when the loop's warning comes after it
        camera_top = "return document.getElementById('camera').getBoundingClientRect().top"
        top = browser.execute_script(camera_top)
        display.event("notice", {"message": completed("pick-banana")})  # as the session says it
        display.event("warning", {"message": "control loop is falling behind: a step took 103.9 ms at 20 Hz"})
        wait.until(lambda b: "falling behind" in by_id(By.ID, "warning").text)
        assert by_id(By.ID, "notice").text == completed("pick-banana")
        assert by_id(By.ID, "notice").get_attribute("role") == "alert"
        assert browser.execute_script(camera_top) == top  # the band keeps its height
    finally:
        browser.quit()
        sockets.close()
        pad.close()
        display.close()
