"""Screenshot a rerun recording in rerun's own web viewer, in headless Chromium (how docs/traces.md's picture
was taken).

    python scripts/trace_screenshot.py RECORDING.rrd OUT.png [--wait 45]

Needs ``chromium`` on the PATH (Debian: ``apt install chromium``) and ``pip install websocket-client``; rerun-sdk
(capbench's pin) serves the viewer. The viewer is WebAssembly drawn with WebGL, here on Chromium's software
rasteriser (SwiftShader), so it is given a real wait (``--wait`` seconds) to load before the capture: a headless
``--screenshot`` with virtual time captures its loading screen.
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

VIEWER_PORT, GRPC_PORT, DEBUG_PORT = 9090, 9876, 9222
WIDTH, HEIGHT = 1600, 900


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recording", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--wait", type=float, default=45.0, help="seconds to let the viewer load")
    args = parser.parse_args()
    import websocket  # websocket-client

    viewer = subprocess.Popen(
        [sys.executable, "-m", "rerun", "--web-viewer", "--web-viewer-port", str(VIEWER_PORT), str(args.recording)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,  # `python -m rerun` starts the viewer binary: both go at the end
    )
    browser = subprocess.Popen(
        ["chromium", "--headless=new", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
         "--ignore-gpu-blocklist", f"--window-size={WIDTH},{HEIGHT}", f"--remote-debugging-port={DEBUG_PORT}",
         "about:blank"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )  # fmt: skip
    try:
        tabs: list[dict] = []
        for _ in range(100):
            try:
                tabs = json.load(urllib.request.urlopen(f"http://127.0.0.1:{DEBUG_PORT}/json"))
                break
            except OSError:
                time.sleep(0.2)
        page = next(t for t in tabs if t["type"] == "page")
        ws = websocket.create_connection(page["webSocketDebuggerUrl"], suppress_origin=True)
        calls = iter(range(1, 1_000_000))

        def call(method: str, **params: object) -> dict:
            n = next(calls)
            ws.send(json.dumps({"id": n, "method": method, "params": params}))
            while True:
                message = json.loads(ws.recv())
                if message.get("id") == n:
                    return message.get("result", message)

        call("Emulation.setDeviceMetricsOverride", width=WIDTH, height=HEIGHT, deviceScaleFactor=1, mobile=False)
        source = f"rerun%2Bhttp%3A%2F%2Flocalhost%3A{GRPC_PORT}%2Fproxy"
        call("Page.navigate", url=f"http://127.0.0.1:{VIEWER_PORT}/?url={source}&renderer=webgl")
        time.sleep(args.wait)
        args.out.write_bytes(base64.b64decode(call("Page.captureScreenshot", format="png")["data"]))
        print(f"wrote {args.out}")
    finally:
        for process in (browser, viewer):
            os.killpg(process.pid, signal.SIGKILL)


if __name__ == "__main__":
    main()
