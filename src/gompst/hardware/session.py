"""Open a UR cell from the composed parameters: the real arm by IP, or the simulated UR.

``robot_ip`` :data:`SIMULATED` (``"simulated"``) builds a :class:`SimulatedUR` over the virtual
cell's nominal physics (the regime's ``cell``), at the motion's start, with its block; any other
value opens ur_rtde's interfaces (``factory``, default :func:`connect_ur_rtde`) and the serial
pressure sensor of ``hardware.pressure``.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from gompst.hardware.settings import URSettings
from gompst.hardware.ur import InterfaceFactory, URCell, connect_ur_rtde, monotonic

SIMULATED = "simulated"
log = logging.getLogger(__name__)


@dataclass
class OpenCell:
    """A cell and how to close it; ``simulated`` is the :class:`SimulatedUR` (or None)."""

    cell: URCell
    simulated: Any = None

    def close(self) -> None:
        self.cell.pressure.close()
        self.cell.interfaces.disconnect()


def hardware_settings(params: Any, robot_ip: str | None = None) -> URSettings:
    """The ``hardware`` group, with ``robot_ip`` (``--robot-ip``) replacing its own."""
    import dataclasses

    from gompst.config import settings

    cfg = settings(params, "hardware", URSettings)
    return dataclasses.replace(cfg, robot_ip=robot_ip) if robot_ip else cfg


def open_ur_cell(
    params: Any,
    robot: Any,
    settings: URSettings,
    *,
    scene: Any,
    start_q: np.ndarray,
    operator: Callable[[str], Any] = input,
    factory: InterfaceFactory = connect_ur_rtde,
    seed: int = 0,
) -> OpenCell:
    """The cell of ``settings.robot_ip`` (module docstring). ``scene``/``start_q`` are used by
    the simulated UR only (the block's scene, the arm's start joints)."""
    from gompst.cell.params import CellParams
    from gompst.config import settings as group
    from gompst.data.label import LossDetector
    from gompst.hardware.pressure import SerialPressure

    detector = group(params, "label.detector", LossDetector)
    obj = params["object"]
    family = (
        (float(obj["footprint_m"][0]), float(obj["footprint_m"][1])),
        float(obj["density_kg_m3"]),
    )
    if settings.robot_ip == SIMULATED:
        from gompst.hardware.simulated_ur import SimulatedUR

        physics = CellParams.from_config(params["cell"]).nominal()
        sim = SimulatedUR(
            scene,
            physics,
            start_q,
            np.random.default_rng(seed),
            settings.period_s,
            settings.vacuum.digital_output,
        )
        pressure = sim.pressure_source(settings.pressure.timeout_s)
        # nothing to re-place: switching the vacuum on grasps the block again
        cell = URCell(
            settings, robot, sim.interfaces(), pressure, sim.clock, detector, log.info, family
        )
        return OpenCell(cell, sim)
    interfaces = factory(settings.robot_ip, settings.controller_hz)
    port = settings.pressure
    pressure = SerialPressure(port.port, port.baud, port.timeout_s, port.reconnect_s, monotonic)
    return OpenCell(
        URCell(settings, robot, interfaces, pressure, monotonic, detector, operator, family)
    )
