"""Boundaries the service relies on: the API process does not load the numerical stack, the job
kinds are registered once on both sides of the broker under the same file names, the frames and
conditions contracts are the engine's, and the backend/worker modules import without cycles."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: what the web process must not import (numerical solvers, plotting, the engine's solver packages)
HEAVY = ("casadi", "matplotlib", "scipy", "trimesh", "engine.predictive", "engine.inverse",
         "engine.muscles", "engine.hip.plots", "worker.runners", "worker.tasks")

#: the engine modules the backend may import: leaf modules of plain numbers and names, the
#: numpy-only readers and implant model it checks uploads and implants with at submission, and the
#: pure readers of results it words the hip and knee recommendations with
BACKEND_ENGINE_MODULES = {
    "engine", "engine.constants", "engine.condition_names", "engine.seat_heights", "engine.frames",
    "engine.spinopelvic", "engine.knee.constants", "engine.hip", "engine.hip.grid", "engine.hip.implant",
    "engine.hip.readers", "engine.knee.measured", "engine.hip.recommendation", "engine.knee.recommendation",
    "engine.knee.validation_statements",
}


def test_importing_the_api_loads_no_solver_or_plotting_code():
    code = ("import sys, backend.main\n"
            f"heavy = {HEAVY!r}\n"
            "print(','.join(sorted(m for m in sys.modules if m.startswith(heavy) and "
            "any(m == h or m.startswith(h + '.') for h in heavy))))\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "", f"importing backend.main loaded {out.stdout.strip()}"


def test_the_api_process_after_mixed_requests_has_loaded_no_solver():
    """120 requests (patients listed and created, jobs of four kinds accepted and refused, an upload,
    plan validation refusals, health) in one API process on SQLite: none loads casadi, numba,
    matplotlib or scipy.optimize (``tests/api_process_probe.py``)."""
    out = subprocess.run([sys.executable, "-m", "tests.api_process_probe"], cwd=REPO, capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    count, *loaded = out.stdout.strip().splitlines()
    assert count == "requests 120", out.stdout
    assert loaded == [], f"the API process loaded {loaded}"


def test_the_api_and_the_worker_list_the_same_kinds_under_the_same_file_names():
    from backend.jobs.kinds import JOB_KINDS
    from worker.runners import RUNNERS

    kind_files = {p.stem for p in (REPO / "backend" / "jobs" / "kinds").glob("*.py")} - {"__init__"}
    runner_files = {p.stem for p in (REPO / "worker" / "runners").glob("*.py")} - {"__init__", "context"}
    assert set(JOB_KINDS) == set(RUNNERS) == kind_files == runner_files
    for name, kind in JOB_KINDS.items():
        assert kind.name == name and kind.description, name
        assert kind.parameters.model_config.get("extra") == "forbid", name
        assert kind.result.model_json_schema()["properties"], name


def test_condition_names_and_profile_mapping_are_the_engines():
    from engine.condition_names import CONDITION_NAMES, PROFILE_CONDITIONS
    from engine.predictive.conditions import CONDITIONS

    assert sorted(CONDITION_NAMES) == sorted(CONDITIONS)
    assert set(PROFILE_CONDITIONS.values()) <= set(CONDITIONS)
    from backend.db.models import Patient

    assert set(PROFILE_CONDITIONS) <= {c.name for c in Patient.__table__.columns}



def test_stored_condition_model_is_the_engines_condition_to_the_byte():
    """A predictive result's ``condition`` (``ConditionUsed``) declares the engine's ``Condition``
    fields and its schema version, and stores every library condition and combination of two
    exactly as ``Condition.to_json`` wrote it before the model existed (same keys, order, values)."""
    import json
    from dataclasses import fields
    from itertools import combinations

    from backend.jobs.kinds.predictive_simulation import ConditionUsed
    from engine.predictive.conditions import CONDITIONS, Condition, combine

    assert list(ConditionUsed.model_json_schema()["properties"]) == sorted(
        [f.name for f in fields(Condition)] + ["schema"])
    cases = [*CONDITIONS.values(), *(combine(a, b) for a, b in combinations(CONDITIONS.values(), 2)),
             CONDITIONS["healthy"].with_(chair_height_scale=0.8, strength_scale=0.9)]
    for condition in cases:
        text = condition.to_json()
        stored = ConditionUsed.model_validate(json.loads(text)).model_dump(mode="json")
        assert json.dumps(stored) == text, condition.name

def test_stored_frames_model_is_the_engines_frames_contract():
    from backend.jobs.frames import FramesColumns
    from engine import frames

    assert tuple(FramesColumns.model_fields) == frames.COLUMNS
    assert [n for n, f in FramesColumns.model_fields.items() if f.is_required()] == list(frames.REQUIRED_COLUMNS)


def _imports(path: Path, package: str, modules: set[str]) -> set[str]:
    """Modules ``path`` imports, at module level or inside a function: a deferred import is still an
    arrow of the graph. ``from x import y`` counts x.y when it is a module, and x unless every y is
    one (``from . import plots`` runs no code of the package beyond what importing it ran)."""
    tree = ast.parse(path.read_text())
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(parts + ([node.module] if node.module else []))
            submodules = {f"{base}.{alias.name}" for alias in node.names} & modules
            found.update(submodules)
            if len(submodules) < len(node.names):
                found.add(base)
    return found


def _module_graph() -> dict[str, set[str]]:
    """Every module of backend/, worker/ and engine/ (migrations aside) -> the modules of the three it imports."""
    modules: dict[str, Path] = {}
    for root in ("backend", "worker", "engine"):
        for path in (REPO / root).rglob("*.py"):
            if "migrations" in path.parts:
                continue
            name = ".".join(path.relative_to(REPO).with_suffix("").parts).removesuffix(".__init__")
            modules[name] = path
    graph = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        graph[name] = {m for m in _imports(path, package, set(modules)) if m in modules and m != name}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    return found


def test_backend_worker_and_engine_modules_import_without_cycles():
    assert _cycles(_module_graph()) == []


def test_the_floors_engine_below_worker_and_backend_backend_never_up_to_the_worker():
    """Every import, function-level ones included: the engine imports nothing of backend/ or
    worker/, the backend nothing of worker/, and the backend only the engine's cheap modules
    (``BACKEND_ENGINE_MODULES``: plain numbers and names, and the numpy readers and the hip implant
    it validates uploads and implants with)."""
    graph = _module_graph()
    for module, imported in graph.items():
        if module.startswith("engine"):
            assert not {m for m in imported if m.startswith(("backend", "worker"))}, module
        if module.startswith("backend"):
            assert not {m for m in imported if m.startswith("worker")}, module
            assert {m for m in imported if m.split(".")[0] == "engine"} <= BACKEND_ENGINE_MODULES, module


def test_the_backend_does_not_import_the_worker_app_and_jobs_do_not_import_schemas():
    """The API publishes with ``backend.jobs.broker``; the worker imports the backend, never the
    reverse. Job kinds are below the API schemas, which compose them."""
    graph = _module_graph()
    for module, imported in graph.items():
        if module.startswith("backend."):
            assert not {m for m in imported if m.startswith(("worker.celery_app", "worker.tasks", "worker.runners"))}, module
        if module.startswith("backend.jobs"):
            assert not {m for m in imported if m.startswith("backend.schemas")}, module
    # function-level imports too: the backend never reaches for the worker's Celery app
    for path in (REPO / "backend").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                assert not (node.module or "").startswith(("worker.celery_app", "worker.tasks", "worker.runners")), path


def test_offline_tools_live_outside_the_runtime_package_without_absolute_paths():
    """Generators that need OpenSim are in ``tools/``; the data they write stay in the engine. No
    source file names a path of one machine (the shared data are found relative to the repository)."""
    assert not list((REPO / "engine").rglob("fit_*from_opensim.py"))
    for root in ("tools", "engine", "backend", "worker", "bench"):
        for path in (REPO / root).rglob("*.py"):
            assert "/work/" not in path.read_text(), path


def test_uvicorn_picks_its_compiled_http_parser_and_event_loop():
    """``make run``, compose and ``bench/bench_api.py`` start uvicorn with its defaults ("auto"), which take
    httptools and uvloop when they are installed (pinned in requirements.lock); without them the API
    parses HTTP with h11 and runs asyncio's loop, both pure Python and dearer per request."""
    from uvicorn.loops.auto import auto_loop_factory
    from uvicorn.protocols.http.auto import AutoHTTPProtocol

    assert AutoHTTPProtocol.__name__ == "HttpToolsProtocol"
    loop = auto_loop_factory()()
    try:
        assert type(loop).__module__.startswith("uvloop")
    finally:
        loop.close()
