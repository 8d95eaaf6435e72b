"""Pressure sources of a real cell: the gripper's manifold sensor on the recorder's clock.

A :class:`PressureSource` hands out the readings that arrived since the last call,
``poll() -> [(t_s, p_kpa), ...]``, with ``t_s`` on the clock the source was given (the backend's
clock, the same one it stamps the joint samples with) and ``p_kpa`` absolute. It raises
:class:`PressureSourceError` (naming the port) when the sensor has been silent for its timeout.

**Serial-line protocol** (:class:`SerialPressure`: an Adafruit MPRLS read by a microcontroller
on USB, one line per sample, ASCII, ``\\n``-terminated, ``\\r`` ignored)::

    P,<seq>,<p_hpa>

``seq`` a decimal counter (0 … 2³²−1, wrapping) incremented per sample, so lost samples show as
gaps; ``p_hpa`` the MPRLS's absolute pressure in hPa (``%.2f``; 0–1724 hPa). Anything else (noise
on the line, a partial line after a reset, a boot banner) is a *garbled* line: counted, logged,
skipped. A reading is stamped with the recorder's clock when its line arrives; the sensor's
conversion time (~5 ms) is the constant lead documented in docs/hardware.md.
"""

from __future__ import annotations

import contextlib
import logging
import re
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

log = logging.getLogger(__name__)

LINE = re.compile(r"^P,(\d{1,10}),(\d{1,4}(?:\.\d{1,4})?)$")
MPRLS_RANGE_HPA = (0.0, 1724.0)  # 0-25 psi absolute


class PressureSourceError(RuntimeError):
    """The pressure sensor cannot be read (stalled, unplugged, wrong port); names the port."""


class PressureSource(Protocol):
    """Readings since the last poll, ``[(t_s, p_kpa absolute)]`` on the recorder's clock."""

    def start(self) -> None: ...

    def poll(self) -> list[tuple[float, float]]: ...

    def close(self) -> None: ...


@dataclass(frozen=True)
class LineStats:
    """What the serial reader saw: valid samples, garbled lines, sequence gaps, reconnects."""

    samples: int
    garbled: int
    gaps: int
    reconnects: int


def parse_line(line: str) -> tuple[int, float] | None:
    """``(seq, p_kpa)`` of one protocol line, None for a garbled one."""
    match = LINE.match(line.strip("\r\n "))
    if match is None:
        return None
    p_hpa = float(match.group(2))
    seq = int(match.group(1))
    if not MPRLS_RANGE_HPA[0] <= p_hpa <= MPRLS_RANGE_HPA[1] or seq >= 2**32:
        return None
    return seq, p_hpa / 10.0


class SerialPressure:
    """The serial-line pressure source (pyserial), read by a background thread.

    Args:
        port: the serial device (a ``/dev/serial/by-id/...`` link survives re-enumeration).
        baud: line rate.
        timeout_s: :meth:`poll` raises :class:`PressureSourceError` when no valid reading has
            arrived for this long (a stalled or unplugged sensor stops the run).
        reconnect_s: after a read error the port is reopened for up to this long.
        clock: the recorder's clock (s); readings are stamped with it on arrival.
    """

    def __init__(
        self,
        port: str,
        baud: int,
        timeout_s: float,
        reconnect_s: float,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.port, self.baud = port, int(baud)
        self.timeout_s, self.reconnect_s = float(timeout_s), float(reconnect_s)
        self.clock = clock
        self._queue: deque[tuple[float, float]] = deque()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._serial = None
        self._last_valid: float | None = None
        self._started_at = 0.0
        self._error: str | None = None
        self._last_seq: int | None = None
        self._samples = self._garbled = self._gaps = self._reconnects = 0

    # -- lifecycle ------------------------------------------------------------------------------
    def start(self) -> None:
        """Open the port and start reading; raises :class:`PressureSourceError` if it cannot."""
        if self._thread is not None:
            return
        self._open()
        self._started_at = self.clock()
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="pressure-serial", daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Stop the reader and close the port (idempotent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        self._close_port()

    def __enter__(self) -> SerialPressure:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def stats(self) -> LineStats:
        with self._lock:
            return LineStats(self._samples, self._garbled, self._gaps, self._reconnects)

    # -- reading --------------------------------------------------------------------------------
    def poll(self) -> list[tuple[float, float]]:
        """Readings since the last poll. Raises :class:`PressureSourceError` if the sensor has
        sent no valid line for ``timeout_s`` or the port could not be reopened."""
        with self._lock:
            out = list(self._queue)
            self._queue.clear()
            error = self._error
            last = self._last_valid
        if error is not None:
            raise PressureSourceError(error)
        since = self._started_at if last is None else last
        silent = self.clock() - since
        if silent > self.timeout_s:
            raise PressureSourceError(
                f"pressure sensor on {self.port}: no valid reading for {silent:.2f} s "
                f"(timeout {self.timeout_s} s): the sensor is stalled or disconnected"
            )
        return out

    def _open(self) -> None:
        import serial

        try:
            self._serial = serial.Serial(self.port, self.baud, timeout=0.05)
        except (serial.SerialException, OSError) as exc:
            raise PressureSourceError(
                f"pressure sensor on {self.port}: cannot open: {exc}"
            ) from None

    def _close_port(self) -> None:
        if self._serial is not None:
            with contextlib.suppress(OSError):
                self._serial.close()
            self._serial = None

    def _reopen(self) -> bool:
        deadline = self.clock() + self.reconnect_s
        self._close_port()
        while not self._stop.is_set():
            try:
                self._open()
            except PressureSourceError:
                if self.clock() >= deadline:
                    return False
                time.sleep(0.02)
                continue
            with self._lock:
                self._reconnects += 1
            log.warning("pressure sensor on %s: reconnected", self.port)
            return True
        return False

    def _run(self) -> None:
        import serial

        buffer = b""
        while not self._stop.is_set():
            try:
                chunk = self._serial.read(256)
            except (serial.SerialException, OSError, TypeError) as exc:
                log.warning("pressure sensor on %s: read failed (%s), reconnecting", self.port, exc)
                buffer = b""
                if not self._reopen():
                    with self._lock:
                        self._error = (
                            f"pressure sensor on {self.port}: lost and not back within "
                            f"{self.reconnect_s} s ({exc})"
                        )
                    return
                continue
            if not chunk:
                continue
            buffer += chunk
            *lines, buffer = buffer.split(b"\n")
            now = self.clock()
            for raw in lines:
                self._accept(raw, now)

    def _accept(self, raw: bytes, now: float) -> None:
        try:
            parsed = parse_line(raw.decode("ascii"))
        except UnicodeDecodeError:
            parsed = None
        with self._lock:
            if parsed is None:
                self._garbled += 1
                log.debug("pressure sensor on %s: garbled line %r", self.port, raw[:40])
                return
            seq, p_kpa = parsed
            if self._last_seq is not None and seq != (self._last_seq + 1) % 2**32:
                self._gaps += 1
            self._last_seq = seq
            self._samples += 1
            self._last_valid = now
            self._queue.append((now, p_kpa))
