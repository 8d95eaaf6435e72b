"""What keeps a fresh ``gompst plan`` process short: cvxpy is imported without ``scipy.stats``
(``gompst.planner.cvx``), and the command's light paths do not load the planner stack."""

from __future__ import annotations

import json
import subprocess
import sys

SCRIPT = """
import json, sys
import numpy as np
import gompst.planner.qp
loaded_with_cvxpy = 'scipy.stats' in sys.modules
from cvxpy.atoms import quantum_rel_entr
value = float(sys.modules['cvxpy.atoms.quantum_rel_entr'].entropy(np.array([0.2, 0.8])))
import scipy.stats
real = type(scipy.stats).__name__ == 'module' and hasattr(scipy.stats, 'norm')
print(json.dumps({'stats_with_cvxpy': loaded_with_cvxpy, 'entropy': value, 'real': real,
                  'same': value == float(scipy.stats.entropy(np.array([0.2, 0.8])))}))
"""


def _run(code: str) -> dict:
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_cvxpy_is_imported_without_scipy_stats_which_still_works_when_used():
    out = _run(SCRIPT)
    assert out["stats_with_cvxpy"] is False
    assert out["real"] is True  # a later `import scipy.stats` is the real module
    assert out["same"] is True  # cvxpy's entropy is scipy's, loaded on first use
    assert abs(out["entropy"] - 0.5004024235381879) < 1e-12


def test_help_and_the_parser_load_no_planner_stack():
    code = (
        "import json, sys; from gompst.cli import build_parser; build_parser(); "
        "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules} & "
        "{'torch', 'pinocchio', 'cvxpy', 'coal', 'mujoco', 'scipy', 'omegaconf', 'toppra', "
        "'numpy'})))"
    )
    assert _run(code) == []
