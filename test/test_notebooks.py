"""The worked examples in doc/examples/ run from top to bottom in a real Jupyter kernel
(ipykernel, driven by nbclient) and their own checks against physics pass."""

from __future__ import annotations

from pathlib import Path

import nbformat
import pytest
from jupyter_client import KernelManager
from nbclient import NotebookClient

EXAMPLES = Path(__file__).resolve().parents[1] / "doc" / "examples"
NOTEBOOKS = sorted(EXAMPLES.glob("*.ipynb"))


def test_the_examples_are_there_and_stored_without_outputs():
    assert {p.name for p in NOTEBOOKS} == {"bench_loop.ipynb", "isolation_curve.ipynb"}
    for path in NOTEBOOKS:
        book = nbformat.read(path, as_version=4)
        nbformat.validate(book)
        assert all(not c.get("outputs") for c in book.cells if c.cell_type == "code"), path.name


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_a_notebook_runs_and_its_checks_pass(path, tmp_path):
    book = nbformat.read(path, as_version=4)
    # over local sockets, not TCP: the kernel is this test's alone (and says nothing about encryption)
    km = KernelManager(kernel_name="python3", transport="ipc", ip=str(tmp_path / "kernel"))
    try:
        NotebookClient(book, km=km, timeout=600, resources={"metadata": {"path": str(tmp_path)}}).execute()
    finally:  # a kernel manager passed in is the caller's to shut down
        if km.has_kernel:
            km.shutdown_kernel()
    printed = "".join(o.get("text", "") for c in book.cells if c.cell_type == "code" for o in c.outputs
                      if o.output_type == "stream")
    errors = [o for c in book.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors
    if path.stem == "isolation_curve":
        assert "of its linear response" in printed and "of its sticking limit" in printed
    else:
        assert printed.count("ledger closes within") == 3
