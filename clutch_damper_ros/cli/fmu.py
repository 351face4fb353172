"""The FMU: fmu."""

from __future__ import annotations

import argparse

from ..model.parameters import ParameterError
from .common import add_model_options, out_dir, parameters_from
from .numbers import positive


def cmd_fmu(args: argparse.Namespace) -> int:
    from ..fmu.build import build_fmu

    params = parameters_from(args)
    h = params["integrator.time_step_s"]
    if args.communication_step <= 0 or abs(args.communication_step / h - round(args.communication_step / h)) > 1e-9:
        raise ParameterError(f"--communication-step {args.communication_step:g}: not a whole number of integrator "
                             f"steps ({h:g} s)")
    out = out_dir(args.out)
    path = build_fmu(params, out, args.communication_step, damper_only=args.damper_only, fmi_version=args.fmi)
    from fmpy.validation import validate_fmu

    problems = validate_fmu(str(path))
    what = "the damper alone, both flange speeds in" if args.damper_only else "the damper in its powertrain"
    print(f"wrote {path} (FMI {args.fmi}.0 co-simulation, {what}, J = {params.elements}); fmpy.validation: "
          + ("no problem" if not problems else "; ".join(problems)))
    if args.measure and not args.damper_only and args.fmi == 2:
        from ..fmu.measure import real_time_factors

        for line in real_time_factors(path, params):
            print(line)
    return 0 if not problems else 1


def register(sub) -> None:
    """This family's commands on the ``clutch-damper`` parser."""
    fm = sub.add_parser("fmu", help="an FMI 2.0 or 3.0 co-simulation FMU of the damper in its powertrain (the "
                                    "project's own binary, fmu/native)")
    add_model_options(fm, "out/fmu")
    fm.add_argument("--communication-step", type=positive, default=1e-3,
                    help="s; a whole number of integrator steps (the FMU's parameter communication_step_s)")
    fm.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version: 2 or 3")
    fm.add_argument("--damper-only", action="store_true",
                    help="the arc springs alone: pump and turbine speeds in, both damper torques out")
    fm.add_argument("--measure", action="store_true",
                    help="also: the paper tip-in in fmpy at 1 ms and 10 ms steps, against the kernel, with real-time factors")
    fm.set_defaults(func=cmd_fmu)
