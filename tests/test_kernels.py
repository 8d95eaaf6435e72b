"""The pinned CPU kernels (gompst.kernels): set before numpy loads, in every stage, or refused.

Each check runs in a fresh interpreter (the libraries read the variables when they load) with the
pins removed from its environment first."""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from gompst.kernels import PINNED_KERNELS

ROOT = Path(__file__).resolve().parents[1]


def _python(code: str, **env: str) -> subprocess.CompletedProcess:
    clean = {k: v for k, v in os.environ.items() if k not in PINNED_KERNELS}
    clean.pop("GOMPST_CPU_KERNELS", None)
    return subprocess.run(
        [sys.executable, "-c", code],
        env={**clean, **env},
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def test_pinned_numpy_dispatches_to_avx2_loops_only():
    """After the pin numpy's SIMD dispatch has no target wider than x86-64-v3 enabled, and the
    other libraries' variables are in the environment that workers inherit."""
    out = _python(
        "import gompst.pinned_kernels, json, os\n"
        "from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__\n"
        "wide = [t for t in __cpu_dispatch__ if t != 'X86_V3' and __cpu_features__.get(t)]\n"
        f"keys = {sorted(PINNED_KERNELS)!r}\n"
        "print(json.dumps({'wide': wide, 'env': {k: os.environ.get(k) for k in keys}}))"
    )
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert result["wide"] == []
    assert result["env"] == PINNED_KERNELS


def test_pin_after_numpy_is_refused_and_native_opts_out():
    late = _python("import numpy\nfrom gompst.kernels import pin_cpu_kernels\npin_cpu_kernels()")
    assert late.returncode != 0
    assert "KernelPinError" in late.stderr
    assert "numpy already imported" in late.stderr
    native = _python(
        "import numpy, os\nfrom gompst.kernels import pin_cpu_kernels\n"
        "print(pin_cpu_kernels(), os.environ.get('ATEN_CPU_CAPABILITY'))",
        GOMPST_CPU_KERNELS="native",
    )
    assert native.returncode == 0, native.stderr
    assert native.stdout.split() == ["False", "None"]


@pytest.mark.parametrize("script", sorted((ROOT / "stages").glob("*.py")), ids=lambda p: p.name)
def test_every_stage_pins_before_anything_else(script):
    """The first import of every stage script (after ``__future__``) is gompst.pinned_kernels."""
    tree = ast.parse(script.read_text(encoding="utf-8"))
    imports = [
        node
        for node in tree.body
        if isinstance(node, ast.Import | ast.ImportFrom)
        and not (isinstance(node, ast.ImportFrom) and node.module == "__future__")
    ]
    first = imports[0]
    assert isinstance(first, ast.Import), script.name
    assert [a.name for a in first.names] == ["gompst.pinned_kernels"], script.name
