"""What the live Rerun view costs a viewer: the node serving at two live rates, Rerun's web viewer
in headless Chromium connected to it, the browser's CPU measured and a screenshot taken after
``--seconds`` (its time panel shows how far the viewer got).  `python docs/measure_live_viewer.py`.

Needs Debian's `chromium` and `playwright` (as docs/make_pictures.py).  Loopback only.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from make_pictures import CHROMIUM, _free_port  # noqa: E402


def _cpu_seconds(pids: list[int]) -> float:
    total = 0.0
    for pid in pids:
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except OSError:
            pass
    return total


def _descendants(pid: int) -> list[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout.split()
    kids = [int(p) for p in out]
    return kids + [g for k in kids for g in _descendants(k)]


def measure(rate_hz: float, seconds: float, png: Path) -> dict:
    from playwright.sync_api import sync_playwright

    grpc, web, web_grpc = _free_port(), _free_port(), _free_port()
    env = dict(os.environ, ROS_DOMAIN_ID=str(150 + os.getpid() % 50), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    node = subprocess.Popen([sys.executable, "-m", "clutch_damper_ros.ros.node", "--ros-args", "-p", "rerun:=serve",
                             "-p", f"rerun_grpc_port:={grpc}", "-p", f"rerun_live_rate_hz:={rate_hz}"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    viewer = subprocess.Popen([str(Path(sys.executable).with_name("rerun")), "--serve-web", "--web-viewer-port", str(web),
                               "--port", str(web_grpc)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(6.0)  # the node is up and running (as in the issue: a viewer that connects 6 s late)
        url = f"http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Fproxy"
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM,
                                        args=["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"])
            page = browser.new_page(viewport={"width": 1600, "height": 1000})
            browsers = [c for c in _descendants(os.getpid()) if c not in (node.pid, viewer.pid)]
            before, start = _cpu_seconds(browsers), time.monotonic()
            page.goto(url)
            time.sleep(seconds)
            browsers = [c for c in _descendants(os.getpid()) if c not in (node.pid, viewer.pid)]
            cpu = (_cpu_seconds(browsers) - before) / (time.monotonic() - start)
            page.screenshot(path=str(png))
            browser.close()
        node_cpu = _cpu_seconds([node.pid])
    finally:
        node.send_signal(signal.SIGINT)
        viewer.terminate()
        node.wait(timeout=20)
        viewer.wait(timeout=10)
    return {"live_rate_hz": rate_hz, "browser_cpu_cores": cpu, "node_cpu_seconds": node_cpu, "screenshot": str(png)}


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, default=40.0)
    parser.add_argument("--rates", type=float, nargs="+", default=[1000.0, 100.0])
    parser.add_argument("--out", type=Path, default=Path("out/live_viewer"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for rate in args.rates:
        r = measure(rate, args.seconds, args.out / f"viewer_{rate:.0f}hz.png")
        print(f"live rate {rate:6.0f} Hz: the browser used {r['browser_cpu_cores']:.2f} cores over {args.seconds:.0f} s; "
              f"screenshot {r['screenshot']} (its time panel: how far the viewer got, "
              f"{args.seconds + 6:.0f} s after the node started)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
