"""The import graph of sim, learner and server: no cycles, and the rules of the docs.

Rules (DESIGN.md §1, docs/ARCHITECTURE.md "Packages and modules"): ``sim``
imports neither ``learner`` nor ``server``; ``learner`` never imports
``server`` and uses ``sim`` only in ``learner.case_studies``,
``learner.airship``, ``learner.envs`` and ``learner.baselines``; neither ``sim``
nor ``learner`` imports an I/O library (MCAP, HTTP, viser, serial, plotting);
the optional extra's libraries (torch, stable-baselines3) are imported only by
``learner.baselines``, inside functions, so nothing needs them to import; the
sweep extra's (ray, optuna) only by ``server.learning.sweeps``, inside functions; the
rooms of ``server`` import only the rooms below them (:data:`SERVER_ROOMS`), and
``server``, ``server.settings`` and ``server.logs`` import none. Cycles are
looked for among the imports that run when a module is imported (module level,
not inside a function, not under ``if TYPE_CHECKING``); the rules hold for every
import.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("sim", "learner", "server")
#: third-party modules that do I/O: never in sim or learner
IO_LIBRARIES = (
    "mcap",
    "fastapi",
    "starlette",
    "uvicorn",
    "viser",
    "serial",
    "httpx",
    "matplotlib",
    "websockets",
)
#: the learner modules that may import sim
LEARNER_USES_SIM = ("learner.case_studies", "learner.airship", "learner.envs", "learner.baselines")
#: the optional extra ``baselines``: imported by learner.baselines only, never at import time
OPTIONAL_LIBRARIES = ("torch", "stable_baselines3")
#: the optional extra ``sweep``: imported by server.learning.sweeps only, never at import time
SWEEP_LIBRARIES = ("ray", "optuna")
#: the rooms of server, lowest first: each imports only the rooms before it
SERVER_ROOMS = (
    "server.recording",
    "server.live",
    "server.learning",
    "server.api",
    "server.studio",
    "server.cli",
)
#: the top of server that every room may import, itself importing no room
SERVER_SHARED = ("server", "server.settings", "server.logs")


@dataclass(frozen=True)
class Import:
    importer: str
    target: str  # a dotted name as written (resolved for relative imports)
    names: tuple[str, ...]  # for ``from target import names``; () for ``import target``
    at_import: bool  # runs when the importer is imported
    line: int


def modules(root: Path, packages: tuple[str, ...]) -> dict[str, Path]:
    """Dotted module name → file, for every .py under ``packages`` of ``root``."""
    out = {}
    for pkg in packages:
        for path in sorted((root / pkg).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def imports_of(name: str, path: Path) -> list[Import]:
    """Every import statement of one module, marked with whether it runs at import time."""
    is_pkg = path.name == "__init__.py"
    out: list[Import] = []

    def visit(node: ast.AST, at_import: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.Import):
                out.extend(Import(name, a.name, (), at_import, child.lineno) for a in child.names)
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = name.split(".") if is_pkg else name.split(".")[:-1]
                    base = base[: len(base) - child.level + 1]
                    target = ".".join(base + ([child.module] if child.module else []))
                else:
                    target = child.module or ""
                out.append(
                    Import(
                        name, target, tuple(a.name for a in child.names), at_import, child.lineno
                    )
                )
            elif isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
                visit(child, False)
            elif isinstance(child, ast.If) and _is_type_checking(child.test):
                for stmt in child.body:
                    visit(ast.Module(body=[stmt], type_ignores=[]), False)
                for stmt in child.orelse:
                    visit(ast.Module(body=[stmt], type_ignores=[]), at_import)
            else:
                visit(child, at_import)

    visit(ast.parse(path.read_text(), str(path)), True)
    return out


def edges(imp: Import, known: set[str]) -> set[str]:
    """The project modules an import runs: the target and its packages (not the
    importer's own packages, which are already being imported) and, for ``from pkg
    import sub``, the submodule ``pkg.sub``."""
    own = {".".join(imp.importer.split(".")[:i]) for i in range(1, imp.importer.count(".") + 1)}
    parts = imp.target.split(".")
    out = {".".join(parts[:i]) for i in range(1, len(parts) + 1)} & known
    out |= {f"{imp.target}.{n}" for n in imp.names} & known
    return out - own - {imp.importer}


def graph(root: Path, packages: tuple[str, ...]) -> tuple[dict[str, set[str]], list[Import]]:
    """Module-level import graph over the project's modules, and every import."""
    found = modules(root, packages)
    known = set(found)
    every = [imp for name, path in found.items() for imp in imports_of(name, path)]
    g: dict[str, set[str]] = {name: set() for name in found}
    for imp in every:
        if imp.at_import:
            g[imp.importer] |= edges(imp, known)
    return g, every


def cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def connect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(g.get(v, ())):
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            connect(v)
    return sorted(out)


def _within(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def violations(every: list[Import]) -> list[str]:
    """Each import that breaks a rule of the module docstring, as ``file:line what``."""
    bad = []
    for imp in every:
        where = f"{imp.importer}:{imp.line} imports {imp.target}"
        top = imp.target.split(".")[0]
        if _within(imp.importer, "sim") and top in ("learner", "server"):
            bad.append(f"{where} (sim imports neither learner nor server)")
        if _within(imp.importer, "learner"):
            if top == "server":
                bad.append(f"{where} (learner never imports server)")
            if top == "sim" and not any(_within(imp.importer, p) for p in LEARNER_USES_SIM):
                bad.append(f"{where} (only {', '.join(LEARNER_USES_SIM)} may import sim)")
        if top in IO_LIBRARIES and imp.importer.split(".")[0] in ("sim", "learner"):
            bad.append(f"{where} (no I/O library in sim or learner)")
        if top in OPTIONAL_LIBRARIES and (
            imp.at_import or not _within(imp.importer, "learner.baselines")
        ):
            bad.append(f"{where} (an optional extra: only inside learner.baselines' functions)")
        if top in SWEEP_LIBRARIES and (
            imp.at_import or not _within(imp.importer, "server.learning.sweeps")
        ):
            bad.append(f"{where} (the sweep extra: only inside server.learning.sweeps' functions)")
        if top == "server":
            bad.extend(f"{where} ({why})" for why in _room_rule(imp))
    return bad


def _room(module: str) -> int | None:
    """The rank of ``module``'s room in :data:`SERVER_ROOMS` (None: shared, or no room)."""
    return next((i for i, room in enumerate(SERVER_ROOMS) if _within(module, room)), None)


def _room_rule(imp: Import) -> list[str]:
    """Why ``imp`` (an import of server) breaks the rooms' order, if it does."""
    targets = [imp.target] + [f"{imp.target}.{n}" for n in imp.names]
    ranks = {r for r in map(_room, targets) if r is not None}
    if not ranks:
        return []
    if imp.importer in SERVER_SHARED:
        return [f"{imp.importer} imports no room of server"]
    own = _room(imp.importer)
    if own is None:  # outside server (tests are not scanned)
        return []
    return [f"{SERVER_ROOMS[own]} imports only the rooms below it" for r in ranks if r > own][:1]


@pytest.fixture(scope="module")
def project() -> tuple[dict[str, set[str]], list[Import]]:
    return graph(ROOT, PACKAGES)


def test_the_project_has_no_import_cycle(project) -> None:
    g, _ = project
    # the graph is read, not empty: a few edges known from the code
    assert "sim.flight_data" in g["server.recording.reader"]
    assert "learner.lwrq" in g["learner.airship.units"]
    assert "learner.airship.learner" not in g["learner.airship.controller"]  # TYPE_CHECKING
    assert "server.live.service" in g["server.studio"]
    assert cycles(g) == []


def test_the_import_rules_of_the_docs_hold(project) -> None:
    _, every = project
    assert violations(every) == []


def test_the_checks_find_a_cycle_and_a_broken_rule(tmp_path: Path) -> None:
    # a made-up project: a <-> b at module level, c -> a inside a function (no cycle),
    # sim -> server, learner -> mcap, a module-level torch and ray in learner (broken rules)
    files = {
        "pkg/__init__.py": "",
        "pkg/a.py": "from pkg import b\n",
        "pkg/b.py": "import pkg.a\n",
        "pkg/c.py": "def f():\n    from pkg import a\n",
        "sim/__init__.py": "",
        "sim/x.py": "def f():\n    import server.app\n",
        "learner/__init__.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
        "    import learner.y\n",
        "learner/y.py": "from mcap.writer import Writer\nimport learner\n",
        "server/__init__.py": "",
        "server/live/__init__.py": "",
        "server/live/x.py": "from server.learning import jobs\n",
        "server/learning/__init__.py": "",
        "server/learning/jobs.py": "from server.live.x import y\n",
        "server/settings.py": "def f():\n    from server.api import app\n",
        "learner/baselines/__init__.py": "import torch\ndef f():\n    import torch\n",
        "learner/z.py": "def f():\n    import ray\n",
    }
    for rel, text in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    g, every = graph(tmp_path, ("pkg", "sim", "learner", "server"))
    assert cycles(g) == [["pkg.a", "pkg.b"], ["server.learning.jobs", "server.live.x"]]
    assert g["pkg.c"] == set() and g["learner"] == set()
    found = sorted(violations(every))
    assert [f.split(" (")[0] for f in found] == [
        "learner.baselines:1 imports torch",
        "learner.y:1 imports mcap.writer",
        "learner.z:2 imports ray",
        "server.live.x:1 imports server.learning",
        "server.settings:2 imports server.api",
        "sim.x:2 imports server.app",
    ]
    assert found[2].startswith("learner.z:2 imports ray (the sweep extra")
    assert found[3].startswith("server.live.x:1 imports server.learning (server.live imports")
    assert found[4].startswith("server.settings:2 imports server.api (server.settings imports")
    assert found[5].startswith("sim.x:2 imports server.app (sim imports")
