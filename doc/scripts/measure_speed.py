"""The speed table of doc/integrator.md: the paper run's first 0.2 s (the step and the first
swing, the stiffest part), J = 10 and 40, both formulations, at the current default, at two
earlier defaults and at issue 19's baseline:

* the default now (``integrator.friction_step: midpoint``), with ``integrator.coarsening: by_order``
  (doc/integrator.md, "Coarsening by order"), and with the friction step the default had before,
  ``integrator.friction_step: end`` ("The friction step");
* session 13's default: the end step, and the bristles' error from their second difference
  (``integrator.bristle_estimate: second_difference``);
* session 8's default: besides, the tolerance relative to the damper torque alone, a friction
  pass wherever the line misses by 1e-6 mu_s |N| and the crossing substep alone held at zero
  wind-up (``relative_to: damper_torque``, ``friction_tolerance: 1e-6``,
  ``hold_at_zero_windup: substep``);
* fixed 0.25 ms steps, friction_tolerance 1e-6, the end step: the settings issue 19 measured, in today's kernel;
* issue 19's kernel itself: the tree of commit 2d01e59 (the last before the issue's first commit;
  RTF 233 consistent and 408 paper at J = 10 on a quiet machine), taken from git into the cache.
  Without git or the repository's history the script says so and leaves it out.

Each setting runs in a process of its own, one after another, ``--rounds`` times; a process
times every case ``--runs`` times and keeps the best, and the table keeps the best over the
rounds.  In a round every process runs on the same CPU, and the rounds take the CPUs in turn:
on these shared machines one CPU can be slower than the other for minutes (one setting came
out x1.4 slower than in the run before, best of 18), and one long-lived process next to
another drifted by as much against it.

    .venv/bin/python doc/scripts/measure_speed.py [--rounds 6] [--runs 3] [--elements 10,40]

The machines are shared: read the ratios within one run, not the RTF across runs.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import subprocess
import sys
import tarfile
from pathlib import Path

SETTINGS = {
    "default": [],
    "coarsening: by_order": ["integrator.coarsening=by_order"],
    "end step": ["integrator.friction_step=end"],
    "session 13's default": ["integrator.friction_step=end", "integrator.bristle_estimate=second_difference"],
    "session 8's default": ["integrator.friction_step=end", "integrator.bristle_estimate=second_difference",
                            "integrator.relative_to=damper_torque",
                            "integrator.friction_tolerance=1e-6", "integrator.hold_at_zero_windup=substep"],
    "fixed 0.25 ms, today's kernel": ["integrator.error_control=false", "integrator.time_step_s=0.00025",
                                      "integrator.friction_tolerance=1e-6", "integrator.friction_step=end"],
}
ELEMENTS = (10, 40)


def cases(elements: tuple[int, ...]) -> list[tuple[int, str]]:
    """The timed cases: each coil count J in both formulations."""
    return [(j, formulation) for j in elements for formulation in ("consistent", "paper")]


CASES = cases(ELEMENTS)
SIMULATED_S = 0.2
FILING_COMMIT = "2d01e59"
FILING = "issue 19's kernel (2d01e59, fixed 0.25 ms)"
# a process's timing loop; the filing's tree has its own API (model.parameters, model.runner,
# model.scenarios), today's the one imported here
TIMING = """
import json, sys
{imports}
compile_kernel()
overrides, runs, seconds = json.loads(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
rows = {{}}
for elements, formulation in json.loads(sys.argv[4]):
    params = load_parameters(None, ["arc_spring.elements=%d" % elements, "arc_spring.formulation=" + formulation]
                             + overrides)
    best = min((run_scenario(params, paper_step(params, seconds), record_interval_s=1e-3) for _ in range(runs)),
               key=lambda r: r.wall_time_s)
    s = best.stats
    rows["%d %s" % (elements, formulation)] = {{
        "wall_time_s": best.wall_time_s, "substeps": s.get("substeps", s["steps"]),
        "refused": s.get("substeps_refused", 0.0), "solves": s["mean_solves_per_step"],
        "peak": s["peak_damper_torque_nm"]}}
print(json.dumps(rows))
"""
TODAY = TIMING.format(imports="""from clutch_damper_ros.inputs.scenarios import paper_step
from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.model.simulation import compile_kernel
from clutch_damper_ros.runs import run_scenario""")
AT_FILING = TIMING.format(imports="""from clutch_damper_ros.model.parameters import load_parameters
from clutch_damper_ros.model.runner import run_scenario
from clutch_damper_ros.model.scenarios import paper_step
from clutch_damper_ros.model.simulation import compile_kernel""")


def filing_tree(commit: str = FILING_COMMIT) -> Path | None:
    """A commit's clutch_damper_ros and config (issue 19's 2d01e59 by default), extracted once
    into the cache."""
    from clutch_damper_ros import cache_dir

    repo = Path(__file__).resolve().parents[2]
    tree = cache_dir() / f"tree-{commit}"
    if not (tree / "clutch_damper_ros").is_dir():
        try:
            archive = subprocess.run(["git", "-C", str(repo), "archive", commit, "clutch_damper_ros", "config"],
                                     check=True, capture_output=True).stdout
        except (OSError, subprocess.CalledProcessError) as error:
            print(f"the tree of {commit} left out: no git archive of it in {repo} ({error})")
            return None
        tree.mkdir(parents=True, exist_ok=True)
        with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
            tar.extractall(tree, filter="data")
    return tree


def timed(code: str, overrides: list[str], runs: int, cpu: int, env: dict | None = None,
          cwd: Path | None = None) -> dict:
    """One process's best runs of every case, on the one CPU ``cpu``."""
    out = subprocess.run([sys.executable, "-c", code, json.dumps(overrides), str(runs), str(SIMULATED_S),
                          json.dumps(CASES)], check=True, capture_output=True, text=True, env=env, cwd=cwd,
                         preexec_fn=lambda: os.sched_setaffinity(0, {cpu}))
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=6)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--baseline", default=FILING_COMMIT, metavar="COMMIT",
                        help=f"the tree to compare with (default {FILING_COMMIT}, issue 19's; a later one runs "
                             f"today's settings on its own default)")
    parser.add_argument("--today-only", action="store_true", help="only the default now, no earlier settings")
    parser.add_argument("--elements", default="10,40", metavar="J,J",
                        help="the coil counts to time (default 10,40; 2 shows what a step costs beside its coils)")
    args = parser.parse_args()
    global FILING, AT_FILING, ELEMENTS, CASES
    try:
        ELEMENTS = tuple(int(j) for j in args.elements.split(","))
    except ValueError:
        parser.error(f"--elements {args.elements!r}: coil counts separated by commas, such as 10,40")
    if not ELEMENTS or min(ELEMENTS) < 1:
        parser.error("--elements: every coil count at least 1")
    CASES = cases(ELEMENTS)
    if args.baseline != FILING_COMMIT:
        FILING, AT_FILING = f"the tree of {args.baseline}", TODAY
    if args.today_only:
        for name in [n for n in SETTINGS if n != next(iter(SETTINGS))]:
            del SETTINGS[name]
    tree = filing_tree(args.baseline)
    filing_env = None
    if tree is not None:
        filing_env = dict(os.environ, PYTHONPATH=str(tree), NUMBA_CACHE_DIR=str(tree / "numba-cache"))
    rows: dict = {}  # (stepping, "J formulation") -> the best run's figures
    cpus = sorted(os.sched_getaffinity(0))
    for round_ in range(args.rounds):
        cpu = cpus[round_ % len(cpus)]  # every setting on the same CPU in a round, each CPU in turn
        takes = [(name, TODAY, overrides, None, None) for name, overrides in SETTINGS.items()]
        if tree is not None:
            takes.append((FILING, AT_FILING, [], filing_env, tree))
        for name, code, overrides, env, cwd in takes:
            for case, row in timed(code, overrides, args.runs, cpu, env, cwd).items():
                if (name, case) not in rows or row["wall_time_s"] < rows[name, case]["wall_time_s"]:
                    rows[name, case] = row
    rtf = {key: SIMULATED_S / row["wall_time_s"] for key, row in rows.items()}
    print("| stepping | J | formulation | RTF | substeps | refused | µs per substep | solves per substep | peak [N·m] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (name, case), row in rows.items():
        elements, formulation = case.split()
        print(f"| {name} | {elements} | {formulation} | {rtf[name, case]:.0f} | {row['substeps']:.0f} "
              f"| {row['refused']:.0f} | {1e6 * row['wall_time_s'] / row['substeps']:.2f} "
              f"| {row['solves']:.2f} | {row['peak']:.2f} |")
    print()
    first = f"{ELEMENTS[0]} consistent"
    for baseline in ([FILING] if tree is not None else []) + ["fixed 0.25 ms, today's kernel"]:
        if (baseline, first) not in rows:
            continue
        for name in [n for n in ("default", "coarsening: by_order", "end step") if (n, first) in rows]:
            for elements in ELEMENTS:
                now = rtf[name, f"{elements} consistent"]
                who, whose = ("the default", "the default's") if name == "default" else (name, "its")
                print(f"- against {baseline}, J = {elements}: {who}, "
                      f"consistent, runs at ×{now / rtf[baseline, f'{elements} consistent']:.2f} its consistent and "
                      f"×{now / rtf[baseline, f'{elements} paper']:.2f} its paper formulation; {whose} paper "
                      f"formulation at ×{rtf[name, f'{elements} paper'] / rtf[baseline, f'{elements} paper']:.2f} "
                      f"its.")
    for elements in ELEMENTS if ("session 8's default", f"{ELEMENTS[0]} paper") in rows else ():
        ratios = [rtf["default", f"{elements} {formulation}"] / rtf[earlier, f"{elements} {formulation}"]
                  for earlier in ("end step", "session 13's default", "session 8's default")
                  for formulation in ("consistent", "paper")]
        print(f"- J = {elements}: the default at ×{ratios[0]:.2f} (consistent) and ×{ratios[1]:.2f} (paper) "
              f"the end step, ×{ratios[2]:.2f} and ×{ratios[3]:.2f} session 13's default, ×{ratios[4]:.2f} and "
              f"×{ratios[5]:.2f} session 8's.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
