"""A full UR RTDE recording in the shape real ones have: 125 columns, the header of Universal
Robots' ``record.py`` (space-separated) or of ur_rtde's ``startFileRecording`` (comma-separated),
the controller's uptime clock, and ``target_current_0..5`` repeated (a public recording whose
output recipe listed ``target_current`` twice has exactly that header).

The pipeline reads ``timestamp``, ``actual_q_*`` and ``actual_qd_*``; every other column is
filled with values of the right kind and scale so a reader that trips over them is caught.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: The RTDE outputs of the recording, in recipe order: (name, width). 125 columns in all.
RTDE_RECIPE: tuple[tuple[str, int], ...] = (
    ("timestamp", 1),
    ("target_q", 6),
    ("target_qd", 6),
    ("target_qdd", 6),
    ("target_current", 6),
    ("target_moment", 6),
    ("actual_q", 6),
    ("actual_qd", 6),
    ("actual_current", 6),
    ("target_current", 6),  # listed twice in the recipe: the header repeats it
    ("joint_control_output", 6),
    ("actual_TCP_pose", 6),
    ("actual_TCP_speed", 6),
    ("actual_TCP_force", 6),
    ("target_TCP_pose", 6),
    ("target_TCP_speed", 6),
    ("actual_digital_input_bits", 1),
    ("joint_temperatures", 6),
    ("actual_execution_time", 1),
    ("robot_mode", 1),
    ("joint_mode", 6),
    ("safety_mode", 1),
    ("actual_tool_accelerometer", 3),
    ("speed_scaling", 1),
    ("target_speed_fraction", 1),
    ("actual_momentum", 1),
    ("actual_main_voltage", 1),
    ("actual_robot_voltage", 1),
    ("actual_robot_current", 1),
    ("actual_joint_voltage", 6),
    ("actual_digital_output_bits", 1),
    ("runtime_state", 1),
    ("robot_status_bits", 1),
)


def rtde_header() -> list[str]:
    """Column names as RTDE clients write them (vector outputs get ``_0 … _{n-1}``)."""
    names: list[str] = []
    for name, width in RTDE_RECIPE:
        names += [name] if width == 1 else [f"{name}_{i}" for i in range(width)]
    return names


def write_rtde_recording(
    path: Path,
    t: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    rng: np.random.Generator,
    separator: str = " ",
    header: list[str] | None = None,
) -> list[str]:
    """Write a recording of joint samples ``t`` (N,) [s, uptime clock], ``q``/``qd`` (N, 6) to
    ``path`` with ``header`` (default :func:`rtde_header`); returns the header written. Values
    are written with ``repr`` (17 significant digits), as RTDE clients do."""
    header = header or rtde_header()
    n = t.size
    columns: dict[int, np.ndarray] = {}
    for j, name in enumerate(header):
        base, _, idx = name.rpartition("_")
        i = int(idx) if idx.isdigit() else 0
        if name == "timestamp":
            columns[j] = t
        elif base == "actual_q":
            columns[j] = q[:, i]
        elif base == "actual_qd":
            columns[j] = qd[:, i]
        elif base == "target_q":
            columns[j] = q[:, i] + rng.normal(0.0, 1e-5, n)
        elif name.endswith("_bits") or name.endswith("_mode") or name == "runtime_state":
            columns[j] = np.full(n, float(rng.integers(0, 8)))
        elif base in ("actual_current", "target_current", "joint_control_output"):
            columns[j] = rng.normal(0.0, 1.5, n)
        elif base == "joint_temperatures":
            columns[j] = 30.0 + rng.normal(0.0, 0.1, n)
        elif "voltage" in name:
            columns[j] = 48.0 + rng.normal(0.0, 0.05, n)
        else:
            columns[j] = rng.normal(0.0, 0.2, n)
    lines = [separator.join(header)]
    for k in range(n):
        lines.append(separator.join(repr(float(columns[j][k])) for j in range(len(header))))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return header
