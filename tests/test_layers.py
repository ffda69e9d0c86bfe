"""DESIGN.md's layers, read from the source: who may import whom, no import cycle, a light kernel.

The import rules are checked on the text of every module (``ast``: every ``import`` statement,
at module level or inside a function, and every ``"package.module:NAME"`` string, the way a
registry names what it loads), so an import that only runs on some path counts too.
"""

from __future__ import annotations

import ast
import importlib.metadata
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
# The layers of code (scenarios/ is data).
PACKAGES = ("runtime", "world", "actors", "learning", "view", "robot", "lab", "baselines", "schemabot")
HEAVY = ("numpy", "scipy", "matplotlib", "dask", "distributed", "pymunk")
# DESIGN.md's table: what each layer may import besides the standard library and itself.
# schemabot/ (the public API) may import everything, and nothing inside imports it.
MAY_IMPORT = {
    "runtime": {"structlog", "looptime"},
    "world": {"numpy", "pymunk"},
    "actors": {"runtime", "world", "numpy", "scipy"},
    "learning": {"runtime", "world", "actors", "numpy", "scipy"},
    "view": {"runtime", "world", "actors", "numpy", "matplotlib", "PIL", "websockets", "mcap"},
    "robot": {"runtime", "world", "actors", "learning", "view"},
    "lab": {"runtime", "numpy", "scipy", "matplotlib", "dask", "distributed"},
    # the learned baselines (docs/rl.md): a tool package, found through entry points; it trains in
    # schemabot/Forage-v0 by its Gymnasium id, as any user of the public environment does; tqdm only
    # to give skrl's (hidden) progress bar a thread lock in pool workers
    "baselines": {"runtime", "actors", "lab", "numpy", "gymnasium", "cma", "skrl", "jax", "flax", "tqdm"},
}
SPEC = re.compile(r"^([A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*):[A-Za-z_]\w*$")  # "package.module:NAME"


def modules(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def is_module(dotted: str) -> bool:
    """A module of the project (Python source, or a compiled extension built from C source)."""
    where = ROOT / Path(*dotted.split("."))
    return (where / "__init__.py").exists() or any(where.with_suffix(s).exists() for s in (".py", ".c"))


def imported(path: Path, *, deferred: bool = True) -> set[str]:
    """Dotted names of the modules ``path`` imports (``from a import b`` gives ``a.b`` if that is a module).

    Imports under ``if TYPE_CHECKING:`` never run and are left out; ``deferred=False`` also
    leaves out those inside functions (they run later, not when the module is imported).
    """
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    names: set[str] = set()
    package = module_name(path) if path.name == "__init__.py" else module_name(path).rpartition(".")[0]

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and not deferred:
            return
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and SPEC.match(node.value):
            module = SPEC.match(node.value).group(1)  # type: ignore[union-attr]
            if is_module(module):
                names.add(module)
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            for alias in node.names:
                names.add(f"{base}.{alias.name}" if is_module(f"{base}.{alias.name}") else base)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    names.discard(module_name(path))  # a module naming itself ("schemabot.env:ForageEnv") imports nothing
    return names


def top_levels(path: Path) -> set[str]:
    return {name.split(".")[0] for name in imported(path)}


@pytest.mark.parametrize("package", sorted(MAY_IMPORT))
def test_each_layer_imports_only_what_the_design_allows(package):
    allowed = MAY_IMPORT[package] | {package} | set(sys.stdlib_module_names) | {"__future__"}
    found = {
        f"{path.relative_to(ROOT)}: {name}" for path in modules(package) for name in sorted(top_levels(path) - allowed)
    }
    assert not found, f"{package}/ may import only {sorted(MAY_IMPORT[package])} and the standard library"


def test_every_package_of_code_has_its_rule():
    assert set(MAY_IMPORT) | {"schemabot"} == set(PACKAGES)
    assert {path.name for path in ROOT.iterdir() if (path / "__init__.py").exists()} == {
        *PACKAGES,
        "scenarios",
        "benchmarks",
    }


def test_a_registry_names_what_it_loads_and_that_counts_as_an_import():
    assert {"actors.schema", "actors.perception"} <= imported(ROOT / "actors" / "registry.py")


def test_the_kernel_is_found_to_import_nothing_else():
    """The rule above must be able to fail: the kernel's own modules are all read."""
    read = {path.name for path in modules("runtime")}
    assert {"__init__.py", "actor.py", "cli.py", "files.py", "scenario.py", "trace.py"} <= read
    assert {"experiment.py", "report.py", "stats.py"}.isdisjoint(read)  # the laboratory is in lab/


def test_nothing_inside_the_project_imports_the_public_api_package():
    found = [
        f"{path.relative_to(ROOT)}"
        for package in PACKAGES
        if package != "schemabot"
        for path in modules(package)
        if "schemabot" in top_levels(path)
    ]
    assert not found


def cycles(packages, *, deferred: bool) -> list[str]:
    graph: dict[str, set[str]] = {}
    for package in packages:
        for path in modules(package):
            graph[module_name(path)] = {
                name for name in imported(path, deferred=deferred) if name.split(".")[0] in packages
            }
    found = []
    state: dict[str, int] = {}  # 1: on the path being explored, 2: done

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for target in sorted(graph.get(node, ())):
            if state.get(target) == 1:
                found.append(" -> ".join(path[path.index(target) :] + [target]))
            elif target not in state:
                visit(target, path + [target])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    return found


def test_no_module_imports_itself_through_others_when_imported():
    assert "actors.schema" in imported(ROOT / "robot" / "wiring.py", deferred=False)  # the graph is read
    assert not cycles(PACKAGES, deferred=False)


def test_no_module_imports_itself_through_others_even_through_deferred_imports():
    assert "learning.train_command" in imported(ROOT / "robot" / "wiring.py", deferred=True)  # deferred, read
    assert not cycles(PACKAGES, deferred=True)


def test_the_cycle_finder_finds_a_cycle(tmp_path, monkeypatch):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "__init__.py").write_text("")
    for name, other in (("a", "b"), ("b", "c"), ("c", "a")):
        (tmp_path / "pkg" / f"{name}.py").write_text(f"def late():\n    from pkg import {other}\n")
    for name in "defghijklm":
        (tmp_path / "pkg" / f"{name}.py").write_text("import os\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert cycles(("pkg",), deferred=True) == ["pkg.a -> pkg.b -> pkg.c -> pkg.a"]
    assert not cycles(("pkg",), deferred=False)


def private_uses_across_modules(package: str) -> list[str]:
    """``obj._name`` or ``from package.x import _name`` where ``_name`` is defined in another module of
    ``package`` and not in the using one (a private name of a library, ``parser._actions``, is not)."""
    trees = {path: ast.parse(path.read_text(encoding="utf-8")) for path in modules(package)}

    def private(name: str) -> bool:
        return name.startswith("_") and not name.startswith("__")

    defined: dict[Path, set[str]] = {}
    for path, tree in trees.items():
        names = set()
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                names.add(node.name)
            elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
                names.add(node.attr)
            elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
                names.add(node.id)
            elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                names.add(node.target.id)
        defined[path] = {name for name in names if private(name)}
    found = []
    for path, tree in trees.items():
        elsewhere = set().union(*(names for other, names in defined.items() if other != path)) - defined[path]
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and private(node.attr) and node.attr in elsewhere:
                if not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")):
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno}: .{node.attr}")
            elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == package:
                found += [f"{path.relative_to(ROOT)}:{node.lineno}: {a.name}" for a in node.names if private(a.name)]
    return found


def test_no_module_of_the_kernel_uses_another_ones_private_names():
    assert not private_uses_across_modules("runtime")


def test_the_private_name_finder_finds_one(tmp_path, monkeypatch):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "__init__.py").write_text("")
    (tmp_path / "pkg" / "a.py").write_text("class A:\n    def _bind(self):\n        self._bus = 1\n")
    (tmp_path / "pkg" / "b.py").write_text("def run(a, parser):\n    a._bind()\n    return parser._actions\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert private_uses_across_modules("pkg") == ["pkg/b.py:2: ._bind"]


LONG_FUNCTION = 66  # [lines] ours: "about 60", with a tenth of slack for a signature or a docstring


def long_functions(package: str) -> list[str]:
    """Functions of ``package`` longer than LONG_FUNCTION lines whose docstring does not say why."""
    found = []
    for path in modules(package):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = (node.end_lineno or node.lineno) - node.lineno + 1
                reason = ast.get_docstring(node) or ""
                if length > LONG_FUNCTION and not ("Long on purpose" in reason or "Orchestration" in reason):
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({length} lines)")
    return found


@pytest.mark.parametrize("package", PACKAGES)
def test_no_function_is_long_without_its_docstring_saying_why(package):
    assert not long_functions(package)


def loaded_after(statement: str) -> set[str]:
    """The top-level packages in ``sys.modules`` after ``statement`` in a fresh interpreter."""
    code = f"import json, sys\n{statement}\nprint(json.dumps(sorted({{m.split('.')[0] for m in sys.modules}})))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT).stdout
    return set(json.loads(out))


def test_import_runtime_loads_no_domain_and_no_numerics():
    loaded = loaded_after("import runtime")
    assert "runtime" in loaded and "structlog" in loaded
    assert loaded.isdisjoint({"actors", "world", "lab", "schemabot", *HEAVY})


def test_import_lab_and_its_commands_load_no_numerics_until_a_report_is_written():
    assert loaded_after("import lab, lab.cli").isdisjoint({"actors", "world", *HEAVY})
    assert {"numpy", "scipy"} <= loaded_after("import lab.report")  # the check can fail


def test_the_laboratorys_commands_reach_the_command_line_by_entry_point():
    from lab.cli import EXPERIMENT, REPORT
    from runtime.cli import COMMANDS_GROUP, build_parser, installed_commands

    points = {point.name: point.value for point in importlib.metadata.entry_points(group=COMMANDS_GROUP)}
    assert points == {"experiment": "lab.cli:EXPERIMENT", "report": "lab.cli:REPORT"}
    assert installed_commands() == [EXPERIMENT, REPORT]
    assert {"experiment", "report"} <= set(build_parser().commands)
