"""What the live Rerun view costs a viewer: the node serving at two live rates, Rerun's web viewer
in headless Chromium connected to it, the browser's CPU measured and a screenshot taken after
``--seconds`` (its time panel shows how far the viewer got).  `python doc/scripts/measure_live_viewer.py`.

Needs Debian's `chromium` and `playwright` (as doc/scripts/make_pictures.py).  Loopback only.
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
from make_pictures import CHROMIUM, _free_port, stop_group  # noqa: E402


def _cpu_seconds(pids: list[int]) -> float:
    from clutch_damper_ros.ros.bench import _cpu_seconds as one

    total = 0.0
    for pid in pids:
        try:
            total += one(pid)
        except OSError:  # a renderer that came and went
            pass
    return total


def _descendants(pid: int) -> list[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout.split()
    kids = [int(p) for p in out]
    return kids + [g for k in kids for g in _descendants(k)]


def measure(rate_hz: float, seconds: float, png: Path, connect_after_s: float = 6.0, limit: str = "64MiB") -> dict:
    from playwright.sync_api import sync_playwright

    grpc, web, web_grpc = _free_port(), _free_port(), _free_port()
    env = dict(os.environ, ROS_DOMAIN_ID=str(150 + os.getpid() % 50), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    node = subprocess.Popen([sys.executable, "-m", "clutch_damper_ros.ros.node", "--ros-args", "-p", "rerun:=serve",
                             "-p", f"rerun_grpc_port:={grpc}", "-p", f"rerun_live_rate_hz:={rate_hz}",
                             "-p", f"rerun_server_memory_limit:={limit}"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    viewer = subprocess.Popen([str(Path(sys.executable).with_name("rerun")), "--serve-web", "--web-viewer-port", str(web),
                               "--port", str(web_grpc)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)
    try:
        time.sleep(connect_after_s)  # the node is up and running (the viewer connected 6 s late)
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
        stop_group(viewer)
        node.wait(timeout=20)
    return {"live_rate_hz": rate_hz, "browser_cpu_cores": cpu, "node_cpu_seconds": node_cpu, "screenshot": str(png)}


def serve_memory(rate_hz: float, limit: str, seconds: float) -> list[tuple[float, float]]:
    """The node's resident memory [MB] every 5 s while it serves with no viewer connected."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(150 + os.getpid() % 50), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    node = subprocess.Popen([sys.executable, "-m", "clutch_damper_ros.ros.node", "--ros-args", "-p", "rerun:=serve",
                             "-p", f"rerun_grpc_port:={_free_port()}", "-p", f"rerun_live_rate_hz:={rate_hz}",
                             "-p", f"rerun_server_memory_limit:={limit}"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    samples = []
    try:
        start = time.monotonic()
        while time.monotonic() - start < seconds:
            time.sleep(5.0)
            rss = next(int(line.split()[1]) for line in Path(f"/proc/{node.pid}/status").read_text().splitlines()
                       if line.startswith("VmRSS"))
            samples.append((time.monotonic() - start, rss / 1024))
    finally:
        node.send_signal(signal.SIGINT)
        node.wait(timeout=20)
    return samples


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, default=40.0)
    parser.add_argument("--rates", type=float, nargs="+", default=[1000.0, 100.0])
    parser.add_argument("--out", type=Path, default=Path("out/live_viewer"))
    parser.add_argument("--late", nargs=2, metavar=("AFTER_S", "LIMIT"), default=None,
                        help="a viewer that connects AFTER_S late to a server holding at most LIMIT")
    parser.add_argument("--memory", nargs=2, metavar=("RATE_HZ", "LIMIT"), default=None,
                        help="instead: the node's memory while serving with no viewer, e.g. --memory 1000 16MiB")
    args = parser.parse_args()
    if args.memory:
        for t, mb in serve_memory(float(args.memory[0]), args.memory[1], args.seconds):
            print(f"{t:5.0f} s: {mb:6.1f} MB resident")
        return 0
    args.out.mkdir(parents=True, exist_ok=True)
    after, limit = (float(args.late[0]), args.late[1]) if args.late else (6.0, "64MiB")
    for rate in args.rates:
        r = measure(rate, args.seconds, args.out / f"viewer_{rate:.0f}hz.png", after, limit)
        print(f"live rate {rate:6.0f} Hz: the browser used {r['browser_cpu_cores']:.2f} cores over {args.seconds:.0f} s; "
              f"screenshot {r['screenshot']} (its time panel: how far the viewer got, "
              f"{args.seconds + after:.0f} s after the node started)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
