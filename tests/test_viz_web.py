"""The interactive viewer: served by viser on localhost, opened in headless Chromium.

The test starts Chromium itself (Debian's ``chromium``) with remote debugging, drives it over
the DevTools protocol, and checks that the viewer's scene arrives and renders: the scene
tree lists our nodes, the screenshot shows the coloured grasp markers, and the page logs no
console error or uncaught exception.  Only that page test needs Chromium (it skips without
it); the server test runs without a browser.  Both skip without viser.
"""

from __future__ import annotations

import base64
import io
import json
import shutil
import socket
import subprocess
import time
import urllib.request

import numpy as np
import pytest

CHROMIUM = next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-default-apps", "--mute-audio", "--window-size=640,480"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class DevTools:
    """A minimal synchronous DevTools-protocol client for one page."""

    def __init__(self, ws_url: str):
        from websockets.sync.client import connect

        self.ws = connect(ws_url, max_size=64 * 2**20, open_timeout=20)
        self.next_id = 0
        self.events: list[dict] = []

    def call(self, method: str, timeout: float = 30.0, **params):
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        deadline = time.monotonic() + timeout
        while True:
            message = json.loads(self.ws.recv(timeout=max(0.1, deadline - time.monotonic())))
            if message.get("id") == self.next_id:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return message.get("result", {})
            self.events.append(message)

    def errors(self) -> list[str]:
        found = []
        for e in self.events:
            method, p = e.get("method"), e.get("params", {})
            if method == "Runtime.exceptionThrown":
                found.append(json.dumps(p.get("exceptionDetails", {}))[:300])
            elif method == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                found.append(" ".join(str(a.get("value", a.get("description", ""))) for a in p.get("args", []))[:300])
            elif method == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
                found.append(p["entry"].get("text", "")[:300])
        return found

    def close(self):
        self.ws.close()


@pytest.fixture
def browser(tmp_path):
    if CHROMIUM is None:
        pytest.skip("no chromium on PATH (apt-get install chromium)")
    pytest.importorskip("websockets.sync.client")
    port = free_port()
    proc = subprocess.Popen([CHROMIUM, *FLAGS, f"--user-data-dir={tmp_path / 'profile'}",
                             f"--remote-debugging-port={port}", "about:blank"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        pages = None
        while time.monotonic() < deadline:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=2) as r:
                    pages = [t for t in json.loads(r.read()) if t.get("type") == "page"]
                if pages:
                    break
            except OSError:
                pass
            if proc.poll() is not None:
                pytest.fail(f"chromium exited with {proc.returncode}")
            time.sleep(0.3)
        if not pages:
            pytest.fail("chromium's DevTools endpoint did not come up")
        tools = DevTools(pages[0]["webSocketDebuggerUrl"])
        yield tools
        tools.close()
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


def screenshot(browser) -> np.ndarray:
    import matplotlib.image

    png = base64.b64decode(browser.call("Page.captureScreenshot", format="png")["data"])
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    return matplotlib.image.imread(io.BytesIO(png), format="png")[..., :3]


def wait_for_text(browser, needles, seconds: float = 60.0) -> str:
    deadline, text = time.monotonic() + seconds, ""
    while time.monotonic() < deadline:
        result = browser.call("Runtime.evaluate", expression="document.body ? document.body.innerText : ''")
        text = result.get("result", {}).get("value", "")
        if all(n in text for n in needles):
            return text
        time.sleep(0.3)
    raise AssertionError(f"the page never showed {needles}: {text[:300]!r}")


def test_viewer_page_renders_the_scene(browser):
    pytest.importorskip("viser")
    import trimesh

    import viser

    from gpnet.grasp import Grasps
    from gpnet.viz.markers import outcome_colours
    from gpnet.viz.web import build_scene

    box = trimesh.creation.box((0.04, 0.06, 0.05))
    box.apply_translation((0, 0, 0.025))
    c1 = np.array([[-0.02, y, 0.04] for y in np.linspace(-0.025, 0.025, 6)])
    grasps = Grasps.from_contacts(c1, c1 * [-1, 1, 1], np.linspace(0.6, 2.5, 6), scores=np.linspace(1, 0, 6))
    colours = outcome_colours(np.array([0, 1, 0, 1, 0, 1]))
    port = free_port()
    server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    try:
        handles = build_scene(server, grasps, colours, mesh=(box.vertices, box.faces), points=box.sample(500))
        for domain in ("Runtime", "Log", "Page"):
            browser.call(f"{domain}.enable")
        browser.call("Page.navigate", url=f"http://127.0.0.1:{port}/")
        wait_for_text(browser, ["grasps shown"])          # the GUI arrived over the websocket
        canvas = browser.call("Runtime.evaluate", expression="document.querySelectorAll('canvas').length")
        assert canvas["result"]["value"] >= 1
        time.sleep(2.0)  # let the software WebGL renderer draw a few frames
        with_grasps = screenshot(browser)
        assert with_grasps.std() > 0.05                    # not a blank page
        handles["grasps"].visible = False                  # hide only the markers ...
        time.sleep(2.0)
        without = screenshot(browser)
        changed = np.abs(with_grasps - without).max(axis=-1) > 0.1
        rows, cols = np.nonzero(changed)
        # ... and the pixels that change are many, and in the 3-D view (not the UI panels)
        assert changed.sum() > 300, f"the grasp markers are not visible ({changed.sum()} pixels changed)"
        h, w = changed.shape
        assert 0.15 * h < rows.mean() < 0.85 * h and 0.2 * w < cols.mean() < 0.8 * w
        import os
        if os.environ.get("GPNET_VIEWER_SHOT"):
            import matplotlib.image

            matplotlib.image.imsave(os.environ["GPNET_VIEWER_SHOT"], with_grasps)
        browser.call("Runtime.evaluate", expression="1")  # drain pending events
        assert browser.errors() == []
    finally:
        server.stop()


def test_serve_viewer_serves_the_client_on_localhost():
    pytest.importorskip("viser")
    from gpnet.grasp import Grasps
    from gpnet.viz.web import serve_viewer

    grasps = Grasps(np.zeros((2, 3)), np.repeat(np.eye(3)[None], 2, axis=0), scores=[1.0, 0.0])
    port = free_port()
    server = serve_viewer(grasps, points=np.random.default_rng(0).normal(0, 0.02, (100, 3)), port=port)
    try:
        assert server.get_host() == "127.0.0.1" and server.get_port() == port
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10) as r:
            assert r.status == 200 and b"<html" in r.read().lower()
    finally:
        server.stop()
