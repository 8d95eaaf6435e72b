"""Interrupted stages leave no litter (issue 20, class 10): the temporaries of a process killed
with SIGKILL inside an atomic write are removed by the next write of the same target; those of a
live process are not."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from gompst.io import atomic_directory, atomic_path, atomic_write_text, remove_stale_temporaries

KILLED_WRITER = """
import os, signal, sys
from pathlib import Path
from gompst.io import atomic_directory, atomic_path
target = Path(sys.argv[1])
kind = sys.argv[2]
ctx = atomic_directory(target) if kind == "dir" else atomic_path(target)
with ctx as tmp:
    if kind == "dir":
        (tmp / "lift_0001").mkdir()
        (tmp / "lift_0001" / "joints.csv").write_text("timestamp\\n")
    else:
        tmp.write_text("half")
    os.kill(os.getpid(), signal.SIGKILL)
"""


def _kill_inside_write(target: Path, kind: str) -> None:
    proc = subprocess.run([sys.executable, "-c", KILLED_WRITER, str(target), kind], check=False)
    assert proc.returncode == -signal.SIGKILL


def _temporaries(target: Path) -> list[Path]:
    return sorted(p for p in target.parent.iterdir() if p.name.startswith(f".{target.name}."))


@pytest.mark.parametrize("kind", ["dir", "file"])
def test_next_run_removes_what_a_killed_run_left(tmp_path: Path, kind: str):
    target = tmp_path / "data" / ("raw" if kind == "dir" else "lifts.csv")
    _kill_inside_write(target, kind)
    first = _temporaries(target)
    assert len(first) == 1  # the litter issue 20 found: data/.raw.* after SIGKILL
    _kill_inside_write(target, kind)  # a second killed run removes the first one's ...
    second = _temporaries(target)
    assert len(second) == 1
    assert second != first  # ... and leaves its own
    assert not target.exists()
    if kind == "dir":
        with atomic_directory(target) as tmp:
            (tmp / "ok").write_text("done")
    else:
        atomic_write_text(target, "done")
    assert _temporaries(target) == []
    assert target.exists()


def test_a_live_writers_temporary_is_kept(tmp_path: Path):
    target = tmp_path / "raw"
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        live = tmp_path / f".raw.{sleeper.pid}.abcd.tmp"
        live.mkdir()
        dead_pid = _dead_pid()
        dead = tmp_path / f".raw.{dead_pid}.efgh.tmp"
        dead.mkdir()
        other = tmp_path / ".raw.backup"  # not ours: no pid, no .tmp suffix
        other.mkdir()
        removed = remove_stale_temporaries(target)
        assert removed == [dead]
        assert live.is_dir()
        assert other.is_dir()
    finally:
        sleeper.kill()
        sleeper.wait()


def _dead_pid() -> int:
    proc = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        capture_output=True,
        text=True,
        check=True,
    )
    pid = int(proc.stdout)
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    return pid


def _fail_inside_write(target: Path) -> None:
    with atomic_path(target) as tmp:
        tmp.write_text("partial")
        raise RuntimeError("interrupted")


def test_atomic_path_still_leaves_nothing_on_an_exception(tmp_path: Path):
    with pytest.raises(RuntimeError):
        _fail_inside_write(tmp_path / "out.json")
    assert list(tmp_path.iterdir()) == []
