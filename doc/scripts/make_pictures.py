"""The documentation's pictures (doc/images/), made from real runs: `make pictures` (or `python doc/scripts/make_pictures.py`).

- the offline figures of the paper run and the hysteresis loops (`clutch-damper simulate`,
  `clutch-damper hysteresis`), and the launch through the slipping clutch (`simulate --scenario launch`);
- the closed-loop comparison (`clutch-damper closed-loop`, lockstep, anti_jerk);
- the designed controller's tip-in per gear (`clutch-damper design-controller`);
- the Rerun view of the paper run, opened in Rerun's web viewer in headless Chromium
  (Debian's `chromium`, driven by `playwright`; no browser is downloaded).

Everything lands in doc/images/.  The browser screenshot needs `chromium` and `playwright`
(`make pictures` installs playwright into the venv; chromium comes from `apt-get install chromium`).
"""

from __future__ import annotations

import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
IMAGES = HERE.parent / "images"
ROOT = HERE.parents[1]
CHROMIUM = "/usr/bin/chromium"


def _cli(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "clutch_damper_ros.cli", *args], check=True)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stop_group(proc: subprocess.Popen) -> None:
    """`rerun` is a Python wrapper that starts the real binary as a child: end the whole group,
    or the binary lives on (and serves at half a core each)."""
    import os
    import signal

    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=10)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def rerun_screenshot(rrd: Path, png: Path, width: int = 1600, height: int = 1000, settle_s: float = 40.0) -> None:
    """The .rrd in Rerun's web viewer, served on loopback, as a person would see it."""
    from playwright.sync_api import sync_playwright

    web, grpc = _free_port(), _free_port()
    rerun = Path(sys.executable).with_name("rerun")
    server = subprocess.Popen([str(rerun), "--serve-web", "--web-viewer-port", str(web), "--port", str(grpc), str(rrd)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        time.sleep(3.0)
        url = f"http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Fproxy"
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM,
                                        args=["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"])
            page = browser.new_page(viewport={"width": width, "height": height})
            page.goto(url)
            time.sleep(settle_s)  # the WebAssembly viewer loads, then ingests the recording
            page.screenshot(path=str(png))
            browser.close()
    finally:
        stop_group(server)


def identify_pictures(out: Path) -> None:
    """The identification example's picture: synthetic loops of a known truth, fitted."""
    from clutch_damper_ros.identification.loops import synthetic_loops
    from clutch_damper_ros.model import load_parameters

    truth = load_parameters().with_overrides({
        "friction.static_coefficient": 0.09, "friction.kinetic_coefficient": 0.09, "arc_spring.rate_n_per_m": 25000.0,
        "arc_spring.mass_kg": 0.14, "friction.stiffness_per_m": 150000.0, "arc_spring.damping_ns_per_m": 3.0,
        "integrator.friction_passes": 4})
    synthetic_loops(truth, [1000.0, 2000.0, 4000.0], out / "loops", noise=0.01, seed=1)
    _cli("identify", str(out / "loops"), "--out", str(out / "fit"))
    shutil.copy(out / "fit" / "loops_fitted.png", IMAGES / "loops_fitted.png")


def launch_picture(out: Path) -> None:
    """The launch through the slipping clutch (clutch-damper simulate --scenario launch; doc/model.md s8)."""
    _cli("simulate", "--scenario", "launch", "--out", str(out))
    shutil.copy(out / "clutch.png", IMAGES / "launch.png")


def dmf_pictures(out: Path) -> None:
    """The dual-mass flywheel's characteristic and isolation against the clutch disc, the
    Campbell diagrams of both installations from 300 rpm, and a racing start's nested coils:
    the elements figure and, with chromium, its Rerun view (doc/dmf.md)."""
    subprocess.run([sys.executable, str(Path(__file__).with_name("measure_dmf.py")), "--picture",
                    str(IMAGES / "dmf.png")], check=True)
    racing = ["launch.pedal=1.0", "launch.pedal_time_s=0.1", "launch.clutch_delay_s=0.2", "launch.clutch_time_s=0.1"]
    _cli("simulate", "--config", str(ROOT / "config" / "dmf.yaml"), "--scenario", "launch", "--duration", "1.0",
         *(a for change in racing for a in ("--set", change)), "--out", str(out / "racing"), "--rerun", "save")
    shutil.copy(out / "racing" / "element_displacements.png", IMAGES / "dmf_elements.png")
    if Path(CHROMIUM).exists():
        rerun_screenshot(out / "racing" / "run.rrd", IMAGES / "rerun_dmf.png")
    for name, config in (("dmf", "dmf.yaml"), ("clutch_disc", "default.yaml")):
        _cli("campbell", "--config", str(ROOT / "config" / config), "--rpm", "300", "3000", "--points", "28",
             "--orders", "2", "--out", str(out / name))
        shutil.copy(out / name / "campbell.png", IMAGES / f"campbell_{name}.png")


def design_pictures(out: Path) -> None:
    """The designed controller's tip-in per gear (clutch-damper design-controller)."""
    _cli("design-controller", "--out", str(out))
    shutil.copy(out / "step_responses.png", IMAGES / "design_step_responses.png")


def main() -> int:
    IMAGES.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        _cli("simulate", "--out", str(out / "paper"), "--rerun", "save")
        for name in ("speeds.png", "damper_torque.png", "element_displacements.png"):
            shutil.copy(out / "paper" / name, IMAGES / name)
        launch_picture(out / "launch")
        dmf_pictures(out / "dmf")
        _cli("hysteresis", "--out", str(out / "hysteresis"))
        shutil.copy(out / "hysteresis" / "hysteresis.png", IMAGES / "hysteresis.png")
        _cli("closed-loop", "--out", str(out / "closed"), "--rerun-save")
        shutil.copy(out / "closed" / "closed_loop.png", IMAGES / "closed_loop.png")
        design_pictures(out / "design")
        _cli("isolation", "--points", "51", "--out", str(out / "isolation"))
        shutil.copy(out / "isolation" / "isolation.png", IMAGES / "isolation.png")
        _cli("sweep", "paper_design", "--out", str(out / "design"))
        shutil.copy(out / "design" / "design.png", IMAGES / "design.png")
        identify_pictures(out / "identify")
        if Path(CHROMIUM).exists():
            rerun_screenshot(out / "paper" / "run.rrd", IMAGES / "rerun_view.png")
            rerun_screenshot(out / "closed" / "closed_loop.rrd", IMAGES / "rerun_closed_loop.png")
        else:
            print(f"no {CHROMIUM}: the Rerun view picture is not made (apt-get install chromium)", file=sys.stderr)
    print(f"pictures in {IMAGES}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
