"""Design studies on Dask: sweep."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ..model.parameters import DEFAULT_CONFIG, ParameterError
from .common import out_dir, write_json
from .numbers import positive_int


def cmd_sweep(args: argparse.Namespace) -> int:
    import pyarrow.parquet as pq

    from ..studies.study import StudyError, load_study, resolve_study_path
    from ..studies.sweep import RESULTS, print_summary, run_study
    from ..visual.study_figures import design_figure, feasible_and_pareto, metric_figures

    try:
        study = load_study(resolve_study_path(args.study))
    except StudyError as exc:
        raise ParameterError(str(exc)) from None
    out = out_dir(args.out)
    if args.workers < 1:
        raise ParameterError(f"--workers {args.workers}: must be >= 1")

    def say(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    try:
        summary = run_study(study, out, scheduler=args.scheduler, workers=args.workers, report=say)
    except KeyboardInterrupt:
        print(f"sweep interrupted; what finished is in {out / 'cases.jsonl'} and {out / RESULTS}; "
              f"run the same command again to go on", file=sys.stderr)
        return 130
    except OSError as exc:
        raise ParameterError(f"--scheduler {args.scheduler}: cannot reach the scheduler: {exc}") from None
    table = pq.read_table(str(out / RESULTS)).to_pydict()
    if study.closed_loop is not None:  # distributions, not one scatter per metric and parameter
        from ..studies.loops import distribution_figure, summary as loop_summary, summary_markdown

        loop = study.closed_loop
        summary["closed_loop"] = loop_summary(table, loop["controllers"], loop["profiles"], study.varied)
        (out / "robustness.md").write_text(summary_markdown(summary["closed_loop"]) + "\n", encoding="utf-8")
        figures = [distribution_figure(table, loop["controllers"], loop["profiles"], out / "distributions.png")]
    else:
        figures = metric_figures(table, study.varied, list(study.metrics), out / "figures")
    if study.design is not None:
        figures.append(design_figure(table, study.design, out / "design.png"))
        feasible, pareto = feasible_and_pareto(table, study.design)
        key, group = study.design["minimise"][0], study.design["group_by"]
        groups = sorted({table[group][i] for i in range(len(feasible))}) if group else [None]
        summary["lowest_feasible"] = []
        for value in groups:
            members = [i for i in np.flatnonzero(feasible) if group is None or table[group][i] == value]
            if members:
                i = min(members, key=lambda j: table[key][j])
                summary["lowest_feasible"].append({"case_id": table["case_id"][i], **{
                    k: table[k][i] for k in dict.fromkeys(study.varied + list(study.design["minimise"]))}})
            else:
                summary["lowest_feasible"].append({"case_id": None, **({group: value} if group else {})})
        summary["feasible"] = int(feasible.sum())
        summary["pareto"] = int(pareto.sum())
    write_json(out / "summary.json", summary)
    print_summary(study, out, summary)
    if study.design is not None:
        print(f"  feasible {summary['feasible']}, on the Pareto front {summary['pareto']}; "
              f"lowest feasible {study.design['minimise'][0]}:")
        for best in summary["lowest_feasible"]:
            rest = ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
                             for k, v in best.items() if k != "case_id")
            print("    " + (rest if best["case_id"] is not None
                            else "no case meets the study's constraints" + (f" at {rest}" if rest else "")))
    if study.closed_loop is not None:
        print((out / "robustness.md").read_text())
    print(f"wrote {out / RESULTS}, summary.json" + (", robustness.md" if study.closed_loop is not None else "")
          + f" and {len(figures)} figures in {out}")
    return 0


def register(sub) -> None:
    """This family's commands on the ``clutch-damper`` parser."""
    sw = sub.add_parser("sweep", help="a design study on Dask: STUDY.yaml's cases, results.parquet and figures")
    shipped = ", ".join(sorted(p.stem for p in (DEFAULT_CONFIG.parent / "studies").glob("*.yaml")))  # as study.py finds them
    sw.add_argument("study", help=f"a study file, or a shipped one by name: {shipped}")
    sw.add_argument("--out", type=Path, default=Path("out/sweep"),
                    help="output folder; a rerun with the same folder skips the finished cases")
    sw.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                    help="an existing Dask scheduler (dask scheduler / dask worker); default: a LocalCluster")
    sw.add_argument("--workers", type=positive_int, default=2, help="LocalCluster worker processes (default 2)")
    sw.set_defaults(func=cmd_sweep)
