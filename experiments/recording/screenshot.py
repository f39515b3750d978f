"""Screenshot a recording in rerun's web viewer, headless, everything on 127.0.0.1.

``python -m pfmf.experiments.recording.screenshot FILE.rrd OUT.png [--wait S]`` serves the file
with ``rerun --web-viewer --bind 127.0.0.1`` (free ports), opens it in headless Chromium
(software WebGL), waits for the viewer to load and draw, and saves a PNG through the
DevTools protocol (over a loopback websocket). Used for docs/images/rerun_viewer.png.
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from pfmf.errors import InputError

CHROMIUM_FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
    "--remote-debugging-address=127.0.0.1", "--remote-debugging-port=0",
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_port(port: int, timeout_s: float) -> None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
            return
        except OSError:
            time.sleep(0.2)
    raise TimeoutError(f"nothing listening on 127.0.0.1:{port} after {timeout_s} s")


def _rerun_exe() -> str:
    import rerun_cli  # here: the rerun CLI's package, needed by this tool alone

    return os.path.join(os.path.dirname(rerun_cli.__file__), "rerun")


def _devtools_ws(user_dir: Path, timeout_s: float) -> str:
    f = user_dir / "DevToolsActivePort"
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if f.exists() and len(f.read_text().split()) >= 2:
            port, path = f.read_text().split()[:2]
            return f"ws://127.0.0.1:{port}{path}"
        time.sleep(0.2)
    raise TimeoutError("Chromium did not open its DevTools port")


def _cdp(ws, method: str, counter: list[int], session: str | None = None, **params):
    counter[0] += 1
    msg = {"id": counter[0], "method": method, "params": params}
    if session:
        msg["sessionId"] = session
    ws.send(json.dumps(msg))
    while True:
        reply = json.loads(ws.recv())
        if reply.get("id") == counter[0]:
            if "error" in reply:
                raise RuntimeError(f"{method}: {reply['error']}")
            return reply.get("result", {})


def screenshot(rrd: Path, out: Path, *, wait_s: float = 60.0, size=(1600, 1000),
               when: str | None = None, colours: int | None = 256) -> Path:
    """Serve ``rrd`` on loopback, load it in headless Chromium, write a PNG to ``out``.

    ``when``: time cursor as ``TIMELINE@VALUE`` (e.g. ``frame@8``); ``colours``: quantise the
    PNG to this many palette colours (small files for the docs), None to keep it RGB.
    """
    from websockets.sync.client import connect  # here: rerun's dependency, this tool's alone

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise InputError("chromium not found (install it: apt-get install -y chromium)")
    web, grpc = _free_port(), _free_port()
    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    server = subprocess.Popen(
        [_rerun_exe(), "--web-viewer", "--bind", "127.0.0.1", "--web-viewer-port", str(web),
         "--port", str(grpc), str(rrd)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        env=env)
    user_dir = Path(tempfile.mkdtemp(prefix="pfmf-chromium-"))
    browser = None
    try:
        _wait_port(web, 30)
        _wait_port(grpc, 30)
        browser = subprocess.Popen(
            [chromium, *CHROMIUM_FLAGS, f"--user-data-dir={user_dir}",
             f"--window-size={size[0]},{size[1]}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        n = [0]
        with connect(_devtools_ws(user_dir, 30), max_size=None, open_timeout=30) as ws:
            target = _cdp(ws, "Target.createTarget", n, url="about:blank")["targetId"]
            session = _cdp(ws, "Target.attachToTarget", n, targetId=target,
                           flatten=True)["sessionId"]
            _cdp(ws, "Emulation.setDeviceMetricsOverride", n, session, width=size[0],
                 height=size[1], deviceScaleFactor=1, mobile=False)
            url = (f"http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}"
                   "%2Fproxy" + (f"#when={when}" if when else ""))
            _cdp(ws, "Page.navigate", n, session, url=url)
            time.sleep(wait_s)
            png = _cdp(ws, "Page.captureScreenshot", n, session, format="png")["data"]
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_bytes(base64.b64decode(png))
        if colours:
            from PIL import Image  # here: matplotlib's dependency, only for quantising

            Image.open(out).convert("RGB").quantize(
                colours, method=Image.Quantize.FASTOCTREE).save(out, optimize=True)
        return out
    finally:
        for proc in (browser, server):
            if proc is not None:
                proc.terminate()
                try:
                    proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    proc.kill()
        shutil.rmtree(user_dir, ignore_errors=True)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("rrd", type=Path)
    p.add_argument("out", type=Path)
    p.add_argument("--wait", type=float, default=60.0, help="seconds to let the viewer draw")
    p.add_argument("--when", default=None, help="time cursor, TIMELINE@VALUE (e.g. frame@8)")
    a = p.parse_args(argv)
    print(screenshot(a.rrd, a.out, wait_s=a.wait, when=a.when))
    return 0


if __name__ == "__main__":
    sys.exit(main())
