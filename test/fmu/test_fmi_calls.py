"""A careless host (test/fmu/fmi_host.py, fmpy's low-level API), each case a process of its own,
for both FMI versions: the host's mistakes get Error with a message that says why, never Fatal
or OK; after Error, reset and free still work; the process exits 0."""

from __future__ import annotations

import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from clutch_damper_ros.fmu.build import build_fmu
from clutch_damper_ros.model import load_parameters

ROOT = Path(__file__).resolve().parents[2]
OK, ERROR = 0, 3
CASES = ("null_debug_logging", "step_before_initialisation", "exit_without_enter", "unknown_reference_then_reset",
         "wrong_type", "nan_step", "time_backwards", "time_jump", "step_after_terminate", "wrong_token",
         "missing_resources", "fixed_after_initialisation", "nan_input", "variable_step")


@pytest.fixture(scope="module")
def answers(tmp_path_factory):
    """{(case, version): (exit code, log text, what the calls returned)}, two processes at a time."""
    params = load_parameters()
    fmus = {2: build_fmu(params, tmp_path_factory.mktemp("fmu2")),
            3: build_fmu(params, tmp_path_factory.mktemp("fmu3"), fmi_version=3)}

    def run(key):
        name, version = key
        done = subprocess.run([sys.executable, "-m", "test.fmu.fmi_host", name, str(version), str(fmus[version])],
                              capture_output=True, text=True, cwd=ROOT, timeout=300)
        lines = done.stdout.strip().splitlines()
        return key, (done.returncode, done.stdout + done.stderr, json.loads(lines[-1]) if lines else {})

    keys = [(c, v) for c in CASES for v in (2, 3)]
    with ThreadPoolExecutor(2) as pool:
        return dict(pool.map(run, keys))


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("name, expected, said", [
    ("null_debug_logging", {"null": ERROR, "initialise": OK}, None),
    ("step_before_initialisation", {"instantiate": OK, "step": ERROR}, "not allowed in the state 'instantiated'"),
    ("exit_without_enter", {"instantiate": OK, "exit": ERROR}, "not allowed in the state 'instantiated'"),
    ("unknown_reference_then_reset", {"initialise": OK, "unknown": ERROR, "step_in_error": ERROR, "reset": OK,
                                      "again": OK}, "no variable has the value reference 999999"),
    ("wrong_type", {"initialise": OK, "integer_on_real": ERROR}, "is not of type"),
    ("nan_step", {"initialise": OK, "step": ERROR}, "communication step size nan s: must be a finite number > 0"),
    ("time_backwards", {"initialise": OK, "first": OK, "back": ERROR}, "time may neither go back nor jump ahead"),
    ("time_jump", {"initialise": OK, "first": OK, "jump": ERROR}, "current communication point 100 s"),
    ("step_after_terminate", {"initialise": OK, "first": OK, "terminate": OK, "step": ERROR},
     "not allowed in the state 'terminated'"),
    ("wrong_token", {"instantiate": -1}, "is not this FMU's"),
    ("missing_resources", {"instantiate": -1}, "/resources' holds no slavemodule.txt"),
    ("fixed_after_initialisation", {"initialise": OK, "set": ERROR}, "is a fixed parameter"),
    ("nan_input", {"initialise": OK, "nan": ERROR, "reset": OK, "again": OK, "inf": ERROR},
     "engine_torque_nm = nan: refused"),
    ("variable_step", {"initialise": OK, "odd": ERROR, "reset": OK, "again": OK}, "steps may vary, in whole 1 ms ticks"),
])
def test_a_careless_host_gets_error_and_a_reason(answers, name, version, expected, said):
    code, log, got = answers[(name, version)]
    assert code == 0, log  # no crash, no abort at exit
    assert {k: got.get(k) for k in expected} == expected, log
    assert "Fatal" not in log and "FATAL" not in log
    if said is not None:
        assert said in log, log


def test_after_error_a_reset_instance_runs_as_a_fresh_one_and_values_read_back_unchanged(answers):
    for version in (2, 3):
        torque = answers[("unknown_reference_then_reset", version)][2]["torque"]
        assert len(torque) == 60 and max(torque) > 50.0  # the tip-in ran after the reset
        fixed = answers[("fixed_after_initialisation", version)][2]
        assert fixed["reads_back"] == fixed["before"] == load_parameters()["arc_spring.rate_n_per_m"]
        steps = answers[("variable_step", version)][2]
        assert steps["torque_2ms"] == steps["torque_1ms"]  # a 2 ms step is two 1 ms ticks, bit for bit
    assert answers[("nan_input", 2)][1].count("refused, inputs must be finite") == 2  # nan, then inf, by name
