"""The speed table of doc/integrator.md: the paper run's first 0.2 s (the step and the first
swing, the stiffest part), J = 10 and 40, both formulations, at the current default and at two
earlier defaults, timed in one process, interleaved, best of ``--repeats``:

* the default now;
* session 8's default: the tolerance relative to the damper torque alone, a friction pass
  wherever the line misses by 1e-6 mu_s |N| (``integrator.relative_to: damper_torque``,
  ``friction_tolerance: 1e-6``);
* fixed 0.25 ms steps, friction_tolerance 1e-6: the settings issue 19 measured, in today's kernel;
* issue 19's kernel itself: the tree of commit 2d01e59 (the last before the issue's first commit;
  RTF 233 consistent and 408 paper at J = 10 on a quiet machine), taken from git into the cache
  and run in a worker process that times a run whenever this one asks, interleaved with the
  others.  Without git or the repository's history the script says so and leaves it out.

    .venv/bin/python doc/scripts/measure_speed.py [--repeats 7]

The machines are shared: read the ratios within one run, not the RTF across runs.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tarfile
from pathlib import Path

from clutch_damper_ros import cache_dir
from clutch_damper_ros.inputs.scenarios import paper_step
from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.model.simulation import compile_kernel
from clutch_damper_ros.runs import run_scenario

SETTINGS = {
    "default": [],
    "session 8's default": ["integrator.relative_to=damper_torque", "integrator.friction_tolerance=1e-6"],
    "fixed 0.25 ms, today's kernel": ["integrator.error_control=false", "integrator.time_step_s=0.00025",
                                      "integrator.friction_tolerance=1e-6"],
}
CASES = [(elements, formulation) for elements in (10, 40) for formulation in ("consistent", "paper")]
SIMULATED_S = 0.2
FILING_COMMIT = "2d01e59"
FILING = "issue 19's kernel (2d01e59, fixed 0.25 ms)"
# the worker: that tree's own API (model.parameters, model.runner, model.scenarios)
WORKER = """
import json, sys
from clutch_damper_ros.model.parameters import load_parameters
from clutch_damper_ros.model.runner import run_scenario
from clutch_damper_ros.model.scenarios import paper_step
from clutch_damper_ros.model.simulation import compile_kernel
compile_kernel()
print("ready", flush=True)
for line in sys.stdin:
    elements, formulation, seconds = line.split()
    params = load_parameters(None, ["arc_spring.elements=" + elements, "arc_spring.formulation=" + formulation])
    result = run_scenario(params, paper_step(params, float(seconds)), record_interval_s=1e-3)
    print(json.dumps({"wall_time_s": result.wall_time_s, "steps": result.stats["steps"],
                      "solves": result.stats["mean_solves_per_step"],
                      "peak": float(result.damper_torque_pump_side_nm.max())}), flush=True)
"""


class FilingKernel:
    """Issue 19's kernel in a worker process, or None where git or the history is missing."""

    @staticmethod
    def start() -> "FilingKernel | None":
        repo = Path(__file__).resolve().parents[2]
        tree = cache_dir() / f"issue19-kernel-{FILING_COMMIT}"
        if not (tree / "clutch_damper_ros").is_dir():
            try:
                archive = subprocess.run(["git", "-C", str(repo), "archive", FILING_COMMIT, "clutch_damper_ros",
                                          "config"], check=True, capture_output=True).stdout
            except (OSError, subprocess.CalledProcessError) as error:
                print(f"issue 19's kernel left out: no git archive of {FILING_COMMIT} in {repo} ({error})")
                return None
            tree.mkdir(parents=True, exist_ok=True)
            with tarfile.open(fileobj=__import__("io").BytesIO(archive)) as tar:
                tar.extractall(tree, filter="data")
        env = dict(os.environ, PYTHONPATH=str(tree), NUMBA_CACHE_DIR=str(tree / "numba-cache"))
        process = subprocess.Popen([sys.executable, "-c", WORKER], cwd=tree, env=env, text=True,
                                   stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        if process.stdout.readline().strip() != "ready":
            raise RuntimeError("issue 19's kernel did not start")
        return FilingKernel(process)

    def __init__(self, process: subprocess.Popen):
        self.process = process

    def run(self, elements: int, formulation: str) -> dict:
        self.process.stdin.write(f"{elements} {formulation} {SIMULATED_S}\n")
        self.process.stdin.flush()
        return json.loads(self.process.stdout.readline())

    def close(self) -> None:
        self.process.stdin.close()
        self.process.wait()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    compile_kernel()
    filing = FilingKernel.start()
    rows: dict = {}  # (stepping, J, formulation) -> the best run's figures

    def keep(key: tuple, row: dict) -> None:
        if key not in rows or row["wall_time_s"] < rows[key]["wall_time_s"]:
            rows[key] = row

    for _ in range(args.repeats):
        for name, overrides in SETTINGS.items():
            for elements, formulation in CASES:
                params = load_parameters(None, [f"arc_spring.elements={elements}",
                                                f"arc_spring.formulation={formulation}"] + overrides)
                result = run_scenario(params, paper_step(params, SIMULATED_S), record_interval_s=1e-3)
                s = result.stats
                keep((name, elements, formulation), {
                    "wall_time_s": result.wall_time_s, "substeps": s["substeps"], "refused": s["substeps_refused"],
                    "solves": s["mean_solves_per_step"], "peak": s["peak_damper_torque_nm"]})
        for elements, formulation in CASES if filing else ():
            row = filing.run(elements, formulation)
            keep((FILING, elements, formulation), {**row, "substeps": row["steps"], "refused": 0.0})
    if filing:
        filing.close()
    rtf = {key: SIMULATED_S / row["wall_time_s"] for key, row in rows.items()}
    print("| stepping | J | formulation | RTF | substeps | refused | µs per substep | solves per substep | peak [N·m] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (name, elements, formulation), row in rows.items():
        print(f"| {name} | {elements} | {formulation} | {rtf[name, elements, formulation]:.0f} | {row['substeps']:.0f} "
              f"| {row['refused']:.0f} | {1e6 * row['wall_time_s'] / row['substeps']:.2f} "
              f"| {row['solves']:.2f} | {row['peak']:.2f} |")
    print()
    before = "session 8's default"
    for baseline in ([FILING] if filing else []) + ["fixed 0.25 ms, today's kernel"]:
        for elements in (10, 40):
            now = rtf["default", elements, "consistent"]
            print(f"- against {baseline}, J = {elements}: the default, consistent, runs at "
                  f"×{now / rtf[baseline, elements, 'consistent']:.2f} its consistent and "
                  f"×{now / rtf[baseline, elements, 'paper']:.2f} its paper formulation; the default's paper "
                  f"formulation at ×{rtf['default', elements, 'paper'] / rtf[baseline, elements, 'paper']:.2f} its.")
    for elements in (10, 40):
        print(f"- J = {elements}: the default, consistent, at ×{rtf['default', elements, 'consistent'] / rtf[before, elements, 'consistent']:.2f} session 8's default.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
