"""The serial pressure source through a real pseudo-terminal pair (os.openpty)."""

from __future__ import annotations

import os
import time

import pytest

from gompst.hardware.pressure import PressureSourceError, SerialPressure, parse_line


def _pty():
    master, slave = os.openpty()
    return master, os.ttyname(slave), slave


def _wait_for(source, n, timeout=2.0):
    out = []
    deadline = time.monotonic() + timeout
    while len(out) < n and time.monotonic() < deadline:
        out += source.poll()
        time.sleep(0.01)
    return out


def test_parse_line():
    assert parse_line("P,7,1013.25\r\n") == (7, pytest.approx(101.325))
    for bad in ("P,7,", "P,x,1000", "1013.25", "P,7,1013.25,9", "P,7,9999.0", "\x00\x13P,1"):
        assert parse_line(bad) is None


def test_readings_garbled_lines_and_gaps(tmp_path):
    master, port, slave = _pty()
    source = SerialPressure(port, 115200, timeout_s=0.5, reconnect_s=0.5)
    try:
        source.start()
        os.write(master, b"boot v1.2\nP,0,1000.00\nP,1,9\x81x,garbage\nP,1,950.50\r\nP,3,900.00\n")
        readings = _wait_for(source, 3)
        assert [p for _, p in readings] == [
            pytest.approx(100.0),
            pytest.approx(95.05),
            pytest.approx(90.0),
        ]
        times = [t for t, _ in readings]
        assert times == sorted(times)  # stamped on arrival with the recorder's clock
        stats = source.stats
        assert (stats.samples, stats.garbled, stats.gaps) == (3, 2, 1)
    finally:
        source.close()
        os.close(master)
        os.close(slave)


def test_stalled_sensor_raises_naming_the_port():
    master, port, slave = _pty()
    source = SerialPressure(port, 115200, timeout_s=0.2, reconnect_s=0.5)
    try:
        source.start()
        os.write(master, b"P,0,1000.00\n")
        assert len(_wait_for(source, 1)) == 1
        time.sleep(0.3)
        with pytest.raises(PressureSourceError, match=f"{port}: no valid reading for .* stalled"):
            source.poll()
    finally:
        source.close()
        os.close(master)
        os.close(slave)


def test_reconnect_after_the_device_goes_away(tmp_path):
    """The port is a symlink (as /dev/serial/by-id/ is); the device vanishes (pty hung up) and
    comes back as another pty behind the same link: readings resume."""
    link = tmp_path / "ttyGRIPPER"
    master, port, slave = _pty()
    link.symlink_to(port)
    source = SerialPressure(str(link), 115200, timeout_s=1.5, reconnect_s=1.0)
    try:
        source.start()
        os.write(master, b"P,0,1000.00\n")
        assert len(_wait_for(source, 1)) == 1
        os.close(master)
        os.close(slave)  # unplugged
        master, port, slave = _pty()
        link.unlink()
        link.symlink_to(port)
        deadline = time.monotonic() + 1.0
        while source.stats.reconnects == 0 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert source.stats.reconnects == 1
        os.write(master, b"P,1,990.00\n")
        assert [p for _, p in _wait_for(source, 1)] == [pytest.approx(99.0)]
    finally:
        source.close()
        os.close(master)
        os.close(slave)


def test_a_device_that_never_comes_back_is_a_clear_error(tmp_path):
    master, port, slave = _pty()
    source = SerialPressure(port, 115200, timeout_s=5.0, reconnect_s=0.2)
    try:
        source.start()
        os.write(master, b"P,0,1000.00\n")
        assert len(_wait_for(source, 1)) == 1
        os.close(master)
        os.close(slave)
        deadline = time.monotonic() + 2.0
        with pytest.raises(PressureSourceError, match=r"lost and not back within 0\.2 s"):  # noqa: PT012
            while time.monotonic() < deadline:
                source.poll()
                time.sleep(0.02)
    finally:
        source.close()


def test_a_missing_port_is_a_clear_error(tmp_path):
    with pytest.raises(PressureSourceError, match="cannot open"):
        SerialPressure(str(tmp_path / "nope"), 115200, 0.5, 0.1).start()
