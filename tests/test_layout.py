"""The package's structure: no import cycles between its modules, counting imports inside
functions (a lazy import that closes a cycle is still a cycle) and leaving out type-only imports;
the network imports without data, samplers, training or I/O of tracks and images."""

import ast
import subprocess
import sys
from pathlib import Path

import ssagcn

ROOT = Path(ssagcn.__file__).parent


def _modules() -> dict[str, Path]:
    out = {}
    for path in ROOT.rglob("*.py"):
        parts = path.relative_to(ROOT.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def _imports(path: Path, modules: set[str]) -> set[str]:
    """The ssagcn modules ``path`` imports anywhere, except inside ``if TYPE_CHECKING:``."""
    tree = ast.parse(path.read_text())
    type_only = {id(node) for branch in ast.walk(tree) if isinstance(branch, ast.If)
                 and getattr(branch.test, "id", None) == "TYPE_CHECKING" for stmt in branch.body for node in ast.walk(stmt)}
    found = set()
    for node in ast.walk(tree):
        if id(node) in type_only:
            continue
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("ssagcn"):
            found.add(node.module)
            found |= {f"{node.module}.{a.name}" for a in node.names}
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
    return found & modules


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` (module -> imported modules), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                return stack[stack.index(d):] + [d]
            if d not in state and (found := visit(d)):
                return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (found := visit(m)):
            return found
    return None


def test_cycle_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycles_between_modules():
    modules = _modules()
    graph = {m: _imports(p, set(modules)) - {m} for m, p in modules.items()}
    # a package imports its own modules to register them; the package facade imports lazily
    graph["ssagcn"] = set()
    for m in graph:
        graph[m] -= {p for p in graph if m.startswith(p + ".")}
    assert _cycle(graph) is None


def test_the_network_imports_no_image_or_file_io():
    """``import ssagcn.models.ssagcn`` loads the network only: no PIL, no track files, scenes or
    caches, no samplers or training."""
    code = ("import sys, ssagcn.models.ssagcn; bad = [m for m in sys.modules if m == 'PIL' or m == 'lightning' or "
            "m.startswith(('ssagcn.data', 'ssagcn.io.tracks', 'ssagcn.io.checksums', 'ssagcn.sampling', "
            "'ssagcn.training', 'ssagcn.inference', 'ssagcn.config'))]; print(bad); sys.exit(1 if bad else 0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
