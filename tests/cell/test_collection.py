"""The cell as the collection's lift: a picklable LiftFunction judged from the logged pressure."""

from __future__ import annotations

import pickle

from omegaconf import OmegaConf

from gompst.cell.collection import CellLift
from gompst.cell.lift import LiftRequest
from gompst.data.rawlog import read_raw_log


def test_cell_lift_pickles_and_agrees_with_the_runner(params, runner, tmp_path):
    """A CellLift sent to another process (pickled before and after its first lift) runs the
    same lift as the runner would: the same log folder, outcome and peak specific force."""
    lift = CellLift(OmegaConf.to_container(params, resolve=True))
    first = lift(1.5, 30.0, 8.0, 150.0, 7, tmp_path / "a")
    again = pickle.loads(pickle.dumps(lift))(1.5, 30.0, 8.0, 150.0, 7, tmp_path / "b")
    assert first == again
    assert first.status in ("held", "failed")
    log = read_raw_log(tmp_path / "a" / first.lift_id)
    assert log.meta.mass_kg == 1.5
    direct = runner.run(LiftRequest(1.5, 30.0, 8.0, 150.0, seed=7))
    assert first.truth_failed == direct.failed
    assert first.peak_specific_force == direct.peak_specific_force
