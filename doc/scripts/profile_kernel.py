"""Where the compiled kernel spends its time (doc/integrator.md, "Speed"): `perf` samples of the
paper run in a loop, attributed to the kernel's functions and, with ``--lines``, to its source
lines.

    .venv/bin/python doc/scripts/profile_kernel.py [--elements 10] [--formulation consistent]
        [--fixed] [--seconds 20] [--lines 30] [--set KEY=VALUE ...]

numba's code has no symbols for `perf`: this script reads the kernel's object file out of the
numba cache (the ELF in the pickled library), finds where numba loaded it, and attributes every
sampled address inside it to a function (`nm`) and a source line (`objdump -dl`).  The object
is built with NUMBA_ENABLE_PROFILING (line tables) in a cache of its own, so the first run
compiles the kernel once (about three minutes).  The figures are of that build, whose inlining
is not quite the release build's (numba's int() and max() stay calls in it), and a line's
share includes what the compiler moved onto it (a function's first line: its argument
handling).  ``--fixed``: fixed 0.25 ms steps (the speed table's baseline) instead of the
default's error control.  Needs `perf` (linux-tools) and binutils; without them it says so.
"""

from __future__ import annotations

import argparse
import collections
import glob
import os
import pickle
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CACHE = Path(tempfile.gettempdir()) / "clutch_damper_profile_cache"


def readable(symbol: str) -> str:
    """``_ZN17clutch_damper_ros5model6kernel4step16solve_and_updateB3v99...`` ->
    ``step.solve_and_update`` (numba's Itanium-style names: length-prefixed parts, then ABI tags)."""
    wrapper = symbol.startswith("_ZN7cpython")
    rest, parts = symbol[len("_ZN7cpython") if wrapper else len("_ZN"):], []
    while rest[:1].isdigit():
        size = re.match(r"\d+", rest).group()
        rest = rest[len(size):]
        parts.append(rest[:int(size)])
        rest = rest[int(size):]
    if "_3clocals_3e" in parts:  # a closure: <locals>, named by the function around it
        parts = parts[:parts.index("_3clocals_3e")]
    name = ".".join(parts[-2:]) if parts else symbol[:60]
    return name + (" (its Python entry)" if wrapper else "")


def symbols(path: str) -> list[tuple[int, int, str]]:
    """(offset, size, name) of the object file's functions, from `nm`."""
    lines = subprocess.run(["nm", "-S", "--defined-only", path], capture_output=True, text=True,
                           check=True).stdout.splitlines()
    return sorted((int(f[0], 16), int(f[1], 16), f[3]) for f in (line.split() for line in lines)
                  if len(f) == 4 and f[2] in "tTW")


def child(args: argparse.Namespace) -> None:
    """Run the case in a loop (under perf), after writing the kernel's object file and where it
    was loaded."""
    from clutch_damper_ros.inputs.scenarios import paper_step
    from clutch_damper_ros.model import load_parameters
    from clutch_damper_ros.model import simulation
    from clutch_damper_ros.runs import run_scenario

    overrides = [f"arc_spring.elements={args.elements}", f"arc_spring.formulation={args.formulation}", *args.set]
    if args.fixed:
        overrides += ["integrator.error_control=false", "integrator.time_step_s=0.00025",
                      "integrator.friction_tolerance=1e-6"]
    params = load_parameters(None, overrides)
    run_scenario(params, paper_step(params, 0.2), record_interval_s=1e-3)  # compiled or loaded
    compiled = list(simulation.kernel.advance.overloads.values())[0]
    name = compiled.fndesc.llvm_func_name
    obj = None
    for path in glob.glob(str(CACHE / "**" / "*advance*.nbc"), recursive=True):
        blob = pickle.loads(Path(path).read_bytes())[0][2][0]  # (name, kind, (object, bitcode))
        if blob[:4] == b"\x7fELF" and name.encode() in blob:
            obj = blob
    if obj is None:
        sys.exit("the kernel's object file is not in the cache " + str(CACHE))
    Path(args.object).write_bytes(obj)
    functions = symbols(args.object)
    base = compiled.library.get_pointer_to_function(name) - next(o for o, _, n in functions if n == name)
    Path(args.object + ".base").write_text(str(base))
    if args.warm:
        return
    until = time.perf_counter() + args.seconds
    while time.perf_counter() < until:
        run_scenario(params, paper_step(params, 0.2), record_interval_s=1e-3)


def report(args: argparse.Namespace, samples: Path) -> None:
    base = int(Path(args.object + ".base").read_text())
    functions = symbols(args.object)
    ips = subprocess.run(["perf", "script", "-i", str(samples), "-F", "ip"], capture_output=True, text=True,
                         check=True).stdout.split()
    by_offset = collections.Counter()
    by_function = collections.Counter()
    for ip in ips:
        offset = int(ip, 16) - base
        owner = next((n for o, s, n in functions if o <= offset < o + s), None)
        if owner is None:
            continue
        by_offset[offset] += 1
        by_function[readable(owner)] += 1
    inside = sum(by_function.values())
    print(f"{len(ips)} samples, {inside} in the kernel's code ({100 * inside / max(len(ips), 1):.0f} %; the rest: "
          "libm's exp and sincos, Python between the calls, the process's start)\n")
    print("| function | share of the kernel's samples |\n|---|---|")
    for function, count in by_function.most_common(12):
        print(f"| {function} | {100 * count / inside:.1f} % |")
    if not args.lines:
        return
    listing = subprocess.run(["objdump", "-dl", "--no-show-raw-insn", args.object], capture_output=True, text=True,
                             check=True).stdout.splitlines()
    by_line = collections.Counter()
    here = ("?", 0)
    for text in listing:
        source = re.match(r"^(/\S+\.py):(\d+)", text)
        if source:
            here = (source.group(1), int(source.group(2)))
            continue
        code = re.match(r"^\s+([0-9a-f]+):", text)
        if code and int(code.group(1), 16) in by_offset:
            by_line[here] += by_offset[int(code.group(1), 16)]
    print("\n| source line | share | text |\n|---|---|---|")
    for (path, number), count in by_line.most_common(args.lines):
        try:
            text = Path(path).read_text().splitlines()[number - 1].strip()[:80]
        except (OSError, IndexError):
            text = ""
        print(f"| {Path(path).name}:{number} | {100 * count / inside:.1f} % | `{text}` |")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--elements", type=int, default=10)
    parser.add_argument("--formulation", choices=("consistent", "paper"), default="consistent")
    parser.add_argument("--fixed", action="store_true", help="fixed 0.25 ms steps instead of error control")
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--lines", type=int, default=0, help="the source lines with the most samples")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--object", help=argparse.SUPPRESS)
    parser.add_argument("--warm", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.seconds <= 0 or args.elements < 1:
        parser.error("--seconds and --elements must be positive")
    if args.child:
        child(args)
        return 0
    missing = [tool for tool in ("perf", "nm", "objdump") if shutil.which(tool) is None]
    if missing:
        print("profile_kernel.py needs " + ", ".join(missing) + " (linux-tools, binutils): not run")
        return 1
    env = dict(os.environ, NUMBA_CACHE_DIR=str(CACHE), NUMBA_ENABLE_PROFILING="1")
    with tempfile.TemporaryDirectory() as folder:
        samples = Path(folder) / "perf.data"
        args.object = str(Path(folder) / "advance.o")
        command = [sys.executable, __file__, "--child", "--object", args.object, "--elements", str(args.elements),
                   "--formulation", args.formulation, "--seconds", str(args.seconds)]
        command += ["--fixed"] if args.fixed else []
        command += [item for setting in args.set for item in ("--set", setting)]
        # compiled into the cache first: the code a compiling process runs is not laid out as the
        # cached object it writes, the code a process that loads it runs is
        if subprocess.run([*command, "--warm"], env=env).returncode != 0:
            # LLVM has aborted on a cache holding an earlier source's debug build: once more, afresh
            print(f"the profiling build failed; again with an empty {CACHE}")
            shutil.rmtree(CACHE, ignore_errors=True)
            subprocess.run([*command, "--warm"], env=env, check=True)
        subprocess.run(["perf", "record", "-q", "-F", "5000", "-o", str(samples), *command], env=env, check=True)
        report(args, samples)
    return 0


if __name__ == "__main__":
    sys.exit(main())
