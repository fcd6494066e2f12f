"""The rules of the house (../shared/DESIGN.md, "Layout"), pinned by walking the package's imports.

Every .py under rmdb_runtime/ is parsed with `ast`; relative imports are resolved and imports
inside functions count too (a lazy import is still an arrow). The rules: no import cycle
between modules, nobody imports another module's underscore names, an arrow only points down
the layer list, and each package's `__init__` says in one line what lives there.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "rmdb_runtime"
ROOT = "rmdb_runtime"

# DESIGN's list, top to bottom; a module may import only from its own layer or a lower one
LAYERS = ["ground", "config", "robot", "drivers", "kv", "motion", "motiondb", "interaction",
          "sensors", "daemon", "experiments", "bench", "cli"]
# top-level modules that are not a layer of their own
GROUND_FLOOR = {"errors", "atomic", "yamlio", "clock", "progress", "schema", "bounded", "wire",
                "client", "paths", "extras"}
LAYER_OF_TOP = {"rules": "interaction"}   # rmdb_runtime.rules: the rule files' import of interaction.rules

# (importer, imported) arrows that point up, each with the reason it is needed; all of them
# are imports inside load_config (nothing heavy is imported with the module itself)
ALLOWED_UPWARD: dict[tuple[str, str], str] = {
    ("rmdb_runtime.config", "rmdb_runtime.drivers"):
        "DESIGN: each driver declares its own options class; the driver.<name> schema is derived from it",
    ("rmdb_runtime.config", "rmdb_runtime.motion.planning.rrt"):
        "TransitionSettings.planner_config() builds the planner's own config type",
    ("rmdb_runtime.config", "rmdb_runtime.motion.planning.transition"):
        "TransitionSettings.planner_config() builds the planner's own config type",
    ("rmdb_runtime.config", "rmdb_runtime.interaction.keywords"):
        "rules.language is checked against the shipped stop-word lists at load",
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def _resolve(importer: str, level: int, module: str | None) -> str:
    if level == 0:
        return module or ""
    base = importer.split(".")
    if not _is_package(importer):
        base = base[:-1]
    base = base[:len(base) - (level - 1)]
    return ".".join(base + ([module] if module else []))


def _imports(name: str):
    """(imported module, [names taken from it], line) for every import in module `name`."""
    tree = ast.parse(MODULES[name].read_text(), filename=str(MODULES[name]))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == ROOT:
                    yield alias.name, [], node.lineno
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(name, node.level, node.module)
            if target.split(".")[0] != ROOT:
                continue
            plain = []
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                if sub in MODULES:      # `from pkg import submodule`
                    yield sub, [], node.lineno
                else:
                    plain.append(alias.name)
            if plain:
                yield target, plain, node.lineno


def _edges() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {m: set() for m in MODULES}
    for m in MODULES:
        for target, _names, _line in _imports(m):
            if target in MODULES and target != m:
                graph[m].add(target)
    return graph


def _layer(name: str) -> int:
    parts = name.split(".")
    if len(parts) == 1:
        return 0
    top = parts[1]
    if top in LAYER_OF_TOP:
        return LAYERS.index(LAYER_OF_TOP[top])
    if top in GROUND_FLOOR:
        return 0
    return LAYERS.index(top)


def _find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle as a list of modules (first == last), or None."""
    colour: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        colour[m] = 1
        stack.append(m)
        for t in sorted(graph[m]):
            if colour.get(t) == 1:
                return stack[stack.index(t):] + [t]
            if t not in colour:
                found = visit(t)
                if found:
                    return found
        stack.pop()
        colour[m] = 2
        return None

    for m in sorted(graph):
        if m not in colour:
            found = visit(m)
            if found:
                return found
    return None


def test_every_module_is_in_a_layer():
    unknown = []
    for m in MODULES:
        try:
            _layer(m)
        except ValueError:
            unknown.append(m)
    assert not unknown, f"modules outside DESIGN's layer list: {unknown}"


def test_no_import_cycle_between_modules():
    cycle = _find_cycle(_edges())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_nobody_imports_another_modules_underscore_names():
    bad = []
    for m in MODULES:
        for target, names, line in _imports(m):
            for n in names:
                if n.startswith("_") and not n.startswith("__") and target != m:
                    bad.append(f"{MODULES[m].relative_to(PACKAGE.parent)}:{line} imports {target}.{n}")
    assert not bad, "private names imported across modules:\n" + "\n".join(bad)


def test_arrows_only_point_down_the_layer_list():
    bad = []
    for m in MODULES:
        for target, _names, line in _imports(m):
            if target not in MODULES or (m, target) in ALLOWED_UPWARD:
                continue
            if _layer(target) > _layer(m):
                bad.append(f"{MODULES[m].relative_to(PACKAGE.parent)}:{line} ({LAYERS[_layer(m)]}) "
                           f"imports {target} ({LAYERS[_layer(target)]})")
    assert not bad, "imports pointing up DESIGN's layer list:\n" + "\n".join(bad)


def test_allowed_upward_arrows_are_still_needed():
    graph = _edges()
    stale = [pair for pair in ALLOWED_UPWARD if pair[1] not in graph.get(pair[0], ())]
    assert not stale, f"documented exceptions no longer used: {stale}"


def test_each_package_init_says_in_one_line_what_lives_there():
    """A one-line docstring, or a one-line summary then a blank line and the details."""
    bad = []
    for path in MODULES.values():
        if path.name != "__init__.py":
            continue
        doc = ast.get_docstring(ast.parse(path.read_text()))
        if not doc or "\n" in doc.strip().split("\n\n")[0]:
            bad.append(f"{path.relative_to(PACKAGE.parent)}: {doc!r}")
    assert not bad, "package __init__ without a one-line docstring:\n" + "\n".join(bad)
