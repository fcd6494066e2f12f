"""What powerful things a rule file can do, found by a simple AST scan (for `rmdb rules check`).

Why: rules are trusted code. They run inside the daemon with its permissions; the time budget
bounds how long they run, not what they do. This scan shows a reviewer at a glance which files
run programs, open sockets, write files or evaluate strings. It is a reading aid, not a
sandbox: anything dynamic (getattr, importlib) slips past it.
"""

from __future__ import annotations

import ast
from pathlib import Path

# module -> what importing it means; calls into these modules are reported too
POWERFUL_MODULES = {
    "os": "operating system", "subprocess": "runs programs", "socket": "network",
    "shutil": "copies / deletes files", "ctypes": "native code", "multiprocessing": "processes",
    "threading": "threads", "signal": "signals", "urllib": "network", "http": "network",
    "requests": "network", "pickle": "unpickling runs code", "importlib": "imports at run time",
}
# dotted calls that act on the world (os.* calls not listed here, such as os.path.join, are fine)
POWERFUL_CALLS = {
    "os.system", "os.popen", "os.fork", "os.kill", "os.remove", "os.unlink", "os.rmdir",
    "os.removedirs", "os.rename", "os.replace", "os.chmod", "os.chown", "os.makedirs",
    "os.mkdir", "os.putenv", "os.setuid", "shutil.rmtree", "shutil.move", "shutil.copy",
    "shutil.copyfile", "shutil.copytree", "pickle.load", "pickle.loads",
}
POWERFUL_PREFIXES = ("os.exec", "os.spawn", "os.posix_spawn", "subprocess.", "socket.", "ctypes.",
                     "multiprocessing.", "urllib.", "http.", "requests.", "importlib.")
BUILTINS = {"eval", "exec", "compile", "__import__"}
WRITE_METHODS = {"write_text", "write_bytes", "unlink", "rmdir", "touch", "mkdir", "rename",  # pathlib; not
                 # "replace", which str has too
                 "chmod", "symlink_to", "hardlink_to"}


def _dotted(node: ast.AST) -> str | None:
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name):
        parts.append(node.id)
        return ".".join(reversed(parts))
    return None


def _writes(call: ast.Call) -> bool:
    """open(...) with a mode that writes, appends, creates or updates."""
    mode = call.args[1] if len(call.args) > 1 else next(
        (k.value for k in call.keywords if k.arg == "mode"), None)
    return isinstance(mode, ast.Constant) and isinstance(mode.value, str) and any(c in mode.value for c in "wax+")


def scan_source(source: str, filename: str = "<rule>") -> list[str]:
    """'line N: what' for each powerful import or call in `source`, in line order."""
    tree = ast.parse(source, filename)
    alias: dict[str, str] = {}  # local name -> dotted origin
    found: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                alias[(a.asname or a.name).split(".")[0]] = a.name if a.asname else a.name.split(".")[0]
                top = a.name.split(".")[0]
                if top in POWERFUL_MODULES:
                    found.append((node.lineno, f"import {a.name} ({POWERFUL_MODULES[top]})"))
        elif isinstance(node, ast.ImportFrom) and node.module:
            top = node.module.split(".")[0]
            for a in node.names:
                alias[a.asname or a.name] = f"{node.module}.{a.name}"
            if top in POWERFUL_MODULES:
                names = ", ".join(a.name for a in node.names)
                found.append((node.lineno, f"from {node.module} import {names} ({POWERFUL_MODULES[top]})"))
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        name = _dotted(node.func) or ""
        head, _, rest = name.partition(".")
        full = alias.get(head, head) + (f".{rest}" if rest else "")
        if full in POWERFUL_CALLS or full.startswith(POWERFUL_PREFIXES):
            found.append((node.lineno, f"{full}()"))
        elif full in BUILTINS:
            found.append((node.lineno, f"{full}() (runs code from a string)"))
        elif full in ("open", "io.open", "builtins.open") and _writes(node):
            found.append((node.lineno, "open() for writing"))
        elif isinstance(node.func, ast.Attribute) and node.func.attr in WRITE_METHODS:
            found.append((node.lineno, f".{node.func.attr}() (writes the file system)"))
    return [f"line {ln}: {what}" for ln, what in sorted(set(found))]


def scan_file(path: str | Path) -> list[str]:
    """scan_source of a file; a file that does not parse reports nothing (its load error does)."""
    try:
        return scan_source(Path(path).read_text(), str(path))
    except (SyntaxError, ValueError, OSError):
        return []
