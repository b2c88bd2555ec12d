"""The reaper of an embedded Ray runtime: nothing of a sweep outlives the process that ran it.

A sweep that starts Ray itself (``server.learning.sweeps``) also starts this
module as a process of its own session (``python -m server.learning.ray_reaper
PID TEMP_DIR``), with a pipe on its stdin; it says ``ready`` on its stdout once it
knows PID's processes, before the sweep starts Ray. Every :data:`POLL_S` the reaper
notes the processes descended from PID since it started (the GCS, the raylet, its
agents and workers; not itself, nor the processes PID already had, such as a studio's
upload validator, nor theirs), reading the parent of each process once, when it first sees it
(:class:`ProcessTable`: a look lists ``/proc`` and reads the ``stat`` of new
processes only, not of every process on a busy machine). When the pipe
closes — the sweep ended, or its process died, even by SIGKILL — it kills (SIGKILL)
every noted process still alive and every process whose command line names TEMP_DIR
(the runtime's own folder, passed to every Ray process), then exits. Ray's own
fate-sharing ends the GCS and the raylet with their parent but leaves agents and
workers running for a while; this does not wait for them. Linux only (``/proc``).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

#: seconds between two looks at the sweep's process tree
POLL_S = 0.2


def _stat(pid: int) -> tuple[int, int] | None:
    """(parent pid, start time in clock ticks) of a live (non-zombie) process, else None."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    if fields[0] in ("Z", "X"):
        return None
    return int(fields[1]), int(fields[19])


def descendants(root: int) -> dict[int, int]:
    """Every live process below ``root``: pid → start time (ticks since boot)."""
    children: dict[int, list[int]] = {}
    started: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            st = _stat(int(entry))
            if st is not None:
                children.setdefault(st[0], []).append(int(entry))
                started[int(entry)] = st[1]
    out: dict[int, int] = {}
    todo = [root]
    while todo:
        for child in children.get(todo.pop(), []):
            if child not in out and child in started:
                out[child] = started[child]
                todo.append(child)
    return out


class ProcessTable:
    """(parent pid, start time) of every live process, each read when first seen.

    A process's parent and start time do not change while it lives (an orphan's new
    parent is not recorded: it stays below the process that started it); a pid that
    vanished from ``/proc`` is forgotten, so a reused pid is read anew."""

    def __init__(self) -> None:
        self.known: dict[int, tuple[int, int]] = {}

    def refresh(self) -> None:
        live = {int(e) for e in os.listdir("/proc") if e.isdigit()}
        for pid in self.known.keys() - live:
            del self.known[pid]
        for pid in live - self.known.keys():
            st = _stat(pid)
            if st is not None:
                self.known[pid] = st

    def descendants(self, root: int, exempt: frozenset[int] = frozenset()) -> dict[int, int]:
        """Every known process below ``root`` but the ``exempt`` ones and those below
        them: pid → start time (ticks since boot)."""
        children: dict[int, list[int]] = {}
        for pid, (parent, _) in self.known.items():
            children.setdefault(parent, []).append(pid)
        out: dict[int, int] = {}
        todo = [root]
        while todo:
            for child in children.get(todo.pop(), []):
                if child not in out and child not in exempt:
                    out[child] = self.known[child][1]
                    todo.append(child)
        return out


def naming(text: str) -> list[int]:
    """Live processes (not this one) whose command line contains ``text``."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit() and int(entry) != os.getpid():
            try:
                with open(f"/proc/{entry}/cmdline", "rb") as f:
                    cmdline = f.read().decode(errors="replace")
            except OSError:
                continue
            if text in cmdline and _stat(int(entry)) is not None:
                found.append(int(entry))
    return found


def reap(noted: dict[int, int], temp_dir: str) -> list[int]:
    """SIGKILL every noted process that still runs (same start time: not a reused pid)
    and every process naming ``temp_dir``; returns the pids signalled."""
    victims = [p for p, t in noted.items() if (st := _stat(p)) is not None and st[1] == t]
    victims += [p for p in naming(temp_dir) if p not in noted] if temp_dir else []
    for pid in victims:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    return victims


def main(argv: list[str]) -> int:
    root, temp_dir = int(argv[0]), argv[1]
    closed = threading.Event()

    def wait_for_eof() -> None:
        while sys.stdin.buffer.read(4096):
            pass
        closed.set()

    threading.Thread(target=wait_for_eof, daemon=True).start()
    noted: dict[int, int] = {}
    table = ProcessTable()
    table.refresh()
    exempt = frozenset(table.descendants(root)) | {os.getpid()}
    sys.stdout.write("ready\n")
    sys.stdout.flush()
    while not closed.wait(POLL_S):
        table.refresh()
        noted.update(table.descendants(root, exempt))
    table.refresh()
    noted.update(table.descendants(root, exempt))
    deadline = time.monotonic() + 5.0
    while reap(noted, temp_dir) and time.monotonic() < deadline:
        time.sleep(0.1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
