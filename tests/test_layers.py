"""Import layers: no import cycles among the modules of legged_rl/ and tasks/, and no module imports
one of a higher layer (the order is written in `legged_rl/__init__.py`; `LAYERS` is it as data).

Every `import` statement counts: at module level, inside functions and under `if TYPE_CHECKING:`.
Names resolved at run time (`"module:attr"` entry points, `importlib`) do not: they are how a lower
layer names code above it without importing it. Importing `a.b.c` also runs the `__init__` of `a`
and `a.b`; those implicit imports are not counted (else a package whose `__init__` imports its own
modules, the usual way to register them, would count as a cycle with each of them).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import legged_rl

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("legged_rl", "tasks")

LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    # Lowest first. A module sits in the layer of the longest prefix naming it (a package and its
    # modules; `pkg.__init__` names the package's own module only).
    ("core", ("legged_rl.__init__", "legged_rl.errors", "legged_rl.atomic", "legged_rl.run_lock",
              "legged_rl.checkpoint", "legged_rl.distributed", "legged_rl.compat", "legged_rl.logging",
              "legged_rl.terrain")),
    # The typed config and the registries, which name tasks' and algorithms' code by string.
    ("config", ("legged_rl.config", "legged_rl.registry", "legged_rl.algorithms", "legged_rl.compose")),
    ("sim", ("legged_rl.sim",)),
    ("terms", ("legged_rl.terms",)),
    ("motion", ("legged_rl.motion",)),
    # The policy contract's schema: what the env's commands, the exporter and the evaluator read.
    ("contract", ("legged_rl.contract",)),
    ("envs", ("legged_rl.envs",)),
    ("tasks", ("tasks",)),
    ("algorithms", ("legged_rl.algos", "legged_rl.models")),
    # algos.fb.prompting is `legged-rl prompt`'s work: it reads a finished run as export and eval do.
    ("train, export, eval", ("legged_rl.train", "legged_rl.export", "legged_rl.eval", "legged_rl.bench",
                             "legged_rl.algos.fb.prompting")),
    ("cli", ("legged_rl.cli",)),
)  # fmt: skip

# Known violations, each to be fixed by whoever owns the module (then its entry goes): the test
# fails on any other, and on an entry that no longer happens.
KNOWN_UPWARD: set[tuple[str, str]] = set()  # (importer, imported)
KNOWN_CYCLES: dict[str, tuple[str, ...]] = {
    # what: the module prefixes a known cycle lies wholly inside
}


def module_files(root: Path, packages: tuple[str, ...] = PACKAGES) -> dict[str, Path]:
    """Dotted module name -> file, for every .py under the packages (a package is its __init__)."""
    found = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def imports_of(name: str, path: Path, modules: set[str]) -> dict[str, int]:
    """The project modules `name` imports anywhere in its file -> the first line doing so."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: dict[str, int] = {}

    def add(target: str, line: int) -> None:
        while target and target not in modules:  # `import a.b.func`-style names: the module that holds it
            target = target.rpartition(".")[0]
        if target and target != name:
            found.setdefault(target, line)

    for node in ast.walk(ast.parse(path.read_text(), str(path))):  # every statement, nested ones too
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name, node.lineno)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: `from . import x`, `from ..a import b`
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([node.module] if node.module else [])])
            for alias in node.names:  # `from pkg import module` imports the module, else pkg itself
                add(f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base, node.lineno)
    return found


def import_graph(root: Path = ROOT, packages: tuple[str, ...] = PACKAGES) -> dict[str, dict[str, int]]:
    files = module_files(root, packages)
    return {name: imports_of(name, path, set(files)) for name, path in files.items()}


def cycles(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in graph.get(node, {}):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:  # node roots a component: pop it
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def _named_by(module: str, prefix: str) -> bool:
    if prefix.endswith(".__init__"):
        return module == prefix.removesuffix(".__init__")
    return module == prefix or module.startswith(prefix + ".")


def layer_of(module: str, layers=LAYERS) -> int | None:
    """Index of the module's layer in `layers` (longest matching prefix), None if none names it."""
    best = None
    for i, (_, prefixes) in enumerate(layers):
        for prefix in prefixes:
            if _named_by(module, prefix) and (best is None or len(prefix) > best[1]):
                best = (i, len(prefix))
    return None if best is None else best[0]


def upward_imports(graph: dict[str, dict[str, int]], layers=LAYERS) -> list[tuple[str, int, str]]:
    """(importer, line, imported) for each import of a module in a higher layer than its importer."""
    return [
        (module, line, target)
        for module, targets in sorted(graph.items())
        for target, line in sorted(targets.items())
        if layer_of(target, layers) > layer_of(module, layers)
    ]


def _within(component: list[str], group: tuple[str, ...]) -> bool:
    return all(any(_named_by(m, g) for g in group) for m in component)


def _known_cycle(component: list[str]) -> bool:
    return any(_within(component, group) for group in KNOWN_CYCLES.values())


@pytest.fixture(scope="module")
def graph() -> dict[str, dict[str, int]]:
    return import_graph()


def test_every_module_has_a_layer(graph) -> None:
    unplaced = [m for m in graph if layer_of(m) is None]
    assert not unplaced, f"place these modules in LAYERS (and legged_rl/__init__.py's order): {unplaced}"


def test_no_import_cycles(graph) -> None:
    new = [c for c in cycles(graph) if not _known_cycle(c)]
    assert not new, "import cycles:\n" + "\n".join(" <-> ".join(c) for c in new)


def test_lower_layers_never_import_higher_ones(graph) -> None:
    names, files = [name for name, _ in LAYERS], module_files(ROOT)
    new = [
        f"{files[m].relative_to(ROOT)}:{line}: {m} ({names[layer_of(m)]}) imports {t} ({names[layer_of(t)]})"
        for m, line, t in upward_imports(graph)
        if (m, t) not in KNOWN_UPWARD
    ]
    assert not new, "imports of a higher layer:\n" + "\n".join(new)


def test_known_violations_still_happen(graph) -> None:
    """A fixed violation leaves the lists, so that it cannot come back unnoticed."""
    upward = {(m, t) for m, _, t in upward_imports(graph)}
    assert upward >= KNOWN_UPWARD, f"fixed, remove from KNOWN_UPWARD: {KNOWN_UPWARD - upward}"
    found = cycles(graph)
    for what, group in KNOWN_CYCLES.items():
        assert any(_within(c, group) for c in found), (
            f"no cycle left among the {what}: remove it from KNOWN_CYCLES"
        )


def test_the_order_is_the_package_docstrings() -> None:
    assert " < ".join(name for name, _ in LAYERS) in " ".join(legged_rl.__doc__.split())


def test_the_checker_catches_a_cycle_and_an_upward_import_however_they_are_written(tmp_path: Path) -> None:
    files = {
        "legged_rl/__init__.py": "",
        "legged_rl/sim/__init__.py": "",
        # Inside a function, and relative: still an import of the envs by the sim.
        "legged_rl/sim/a.py": "def f():\n    from ..envs import b\n",
        "legged_rl/envs/__init__.py": "",
        # Only for type checkers: still counted.
        "legged_rl/envs/b.py": "import typing\nif typing.TYPE_CHECKING:\n    import legged_rl.sim.a\n",
        "legged_rl/envs/c.py": "from legged_rl.sim.a import f\nfrom legged_rl.envs import b\n",
    }
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    synthetic = import_graph(tmp_path, ("legged_rl",))
    assert synthetic["legged_rl.sim.a"] == {"legged_rl.envs.b": 2}
    assert synthetic["legged_rl.envs.c"] == {"legged_rl.sim.a": 1, "legged_rl.envs.b": 2}
    assert cycles(synthetic) == [["legged_rl.envs.b", "legged_rl.sim.a"]]
    assert upward_imports(synthetic) == [("legged_rl.sim.a", 2, "legged_rl.envs.b")]
    # Put the other way round, the same import is downward and the envs' import of the sim is upward.
    flipped = (("envs", ("legged_rl.envs",)), ("sim", ("legged_rl.__init__", "legged_rl.sim")))
    assert upward_imports(synthetic, flipped) == [
        ("legged_rl.envs.b", 3, "legged_rl.sim.a"),
        ("legged_rl.envs.c", 1, "legged_rl.sim.a"),
    ]
