"""The simulated board from Python: builds the sketch and ``simboard`` (``make -C
server/arduino``), runs it, sends it receiver commands and collects what it reports.

``simboard`` runs the built ``rc_reader.elf`` on a simulated ATmega328P at 16 MHz paced
to the wall clock, drives D2–D5 with 50 Hz RC frames and bridges the UART to a pty (its
header comment lists the commands). Its report times are ``CLOCK_MONOTONIC`` seconds,
the clock of :func:`time.monotonic`.
"""

from __future__ import annotations

import subprocess
import threading
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
BUILD = HERE / "build"
FIRMWARE = BUILD / "rc_reader.elf"
SIMBOARD = BUILD / "simboard"


def build() -> None:
    """Build (or bring up to date) the firmware and ``simboard``; raises with make's output."""
    done = subprocess.run(["make", "-s", "-C", str(HERE)], capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(
            "the firmware build failed (`make install` apt-installs gcc-avr, "
            "avr-libc, arduino-core-avr, simavr, libsimavr-dev):\n" + done.stdout + done.stderr
        )


@dataclass(frozen=True)
class Tx:
    """One line the board sent: simulated time (s), wall time (monotonic s), the bytes."""

    sim_s: float
    wall_s: float
    line: bytes


class SimBoard:
    """A running ``simboard``; ``link`` is a symlink to its pty (the serial port).

    Args:
        link: where to put the symlink to the pty.
        widths: the four channel widths at start, µs.
        gap_us: the gap between one channel's falling edge and the next one's rise, µs.
        period_us: the receiver's frame period, µs.
    """

    def __init__(
        self,
        link: Path,
        widths: tuple[int, int, int, int] = (1500, 1500, 1000, 1500),
        gap_us: int = 0,
        period_us: int = 20000,
    ) -> None:
        build()
        self.link = link
        self.tx: list[Tx] = []
        self.edges: list[float] = []
        self.last: list[tuple[float, float]] = []
        self._replies: list[str] = []
        self._cond = threading.Condition()
        self.proc = subprocess.Popen(
            [
                str(SIMBOARD),
                "-l",
                str(link),
                "-w",
                ",".join(map(str, widths)),
                "-g",
                str(gap_us),
                "-p",
                str(period_us),
                str(FIRMWARE),
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        assert self.proc.stdout is not None
        first = self.proc.stdout.readline()
        if not first.startswith("pty "):
            self.proc.kill()
            raise RuntimeError(f"simboard did not start: {first!r}")
        self.pty = first.split(" ", 1)[1].strip()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for raw in self.proc.stdout:
            kind, _, rest = raw.rstrip("\n").partition(" ")
            with self._cond:
                if kind == "tx":
                    sim_s, wall_s, line = (rest.split(" ", 2) + [""])[:3]
                    self.tx.append(Tx(float(sim_s), float(wall_s), line.encode()))
                elif kind == "edge":
                    self.edges.append(float(rest))
                elif kind == "last":
                    sim_s, wall_s = rest.split()
                    self.last.append((float(sim_s), float(wall_s)))
                else:
                    self._replies.append(raw.strip())
                self._cond.notify_all()

    def send(self, command: str, timeout_s: float = 5.0) -> str:
        """One command; returns its reply (``ok``, ``error ...`` or a ``stat`` line)."""
        assert self.proc.stdin is not None
        with self._cond:
            n = len(self._replies)
            self.proc.stdin.write(command + "\n")
            self.proc.stdin.flush()
            if not self._cond.wait_for(lambda: len(self._replies) > n, timeout_s):
                raise TimeoutError(f"simboard did not answer {command!r}")
            return self._replies[n]

    def wait_for(self, what: str, predicate: object, timeout_s: float = 5.0) -> None:
        """Wait until ``predicate()`` (called under the report lock) holds."""
        with self._cond:
            if not self._cond.wait_for(predicate, timeout_s):  # type: ignore[arg-type]
                raise TimeoutError(f"simboard: not within {timeout_s} s: {what}")

    def set_widths(self, *widths: int) -> float:
        """New widths from the next frame on; returns the wall time of that frame's last
        falling edge (monotonic s)."""
        with self._cond:
            n = len(self.edges)
        assert self.send("w " + " ".join(map(str, widths))) == "ok"
        self.wait_for("the frame with the new widths", lambda: len(self.edges) > n)
        return self.edges[n]

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._reader.join(2)
