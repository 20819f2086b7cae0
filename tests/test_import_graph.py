"""The package's import graph has no cycle, counting imports inside functions too (a lazy import
that only dodges a cycle still is one) and the packages whose ``__init__`` an import runs; imports
under ``if TYPE_CHECKING:`` never run and do not count."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "ghc_gym"
#: Compiled modules (no Python source; they import nothing of the package).
EXTENSIONS = {"ghc_gym.controller._engine"}


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _runtime_nodes(tree: ast.AST):
    """Every node of ``tree`` except those under ``if TYPE_CHECKING:`` (never run)."""
    stack = [tree]
    while stack:
        node = stack.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            name = getattr(getattr(child, "test", None), "id", None) or getattr(
                getattr(child, "test", None), "attr", None
            )
            if isinstance(child, ast.If) and name == "TYPE_CHECKING":
                stack.extend(child.orelse)
                continue
            stack.append(child)


def import_graph() -> dict[str, set[str]]:
    """Module -> the ghc_gym modules it imports (a name imported from a package that is a
    submodule of it counts as that submodule)."""
    sources = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    modules = {*sources, *EXTENSIONS}
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for name, path in sources.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in _runtime_nodes(ast.parse(path.read_text())):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join([*anchor, base] if base else anchor)
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
            # importing a.b.c runs the packages' __init__ first: a.b is imported too
            parents = {t.rsplit(".", k)[0] for t in targets for k in range(1, t.count(".") + 1)}
            targets = [*targets, *(p for p in parents if p.startswith("ghc_gym.") and p != package)]
            graph[name].update(t for t in targets if t in modules and t != name)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a list of modules (first == last), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt) :] + [nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def test_the_cycle_finder_finds_a_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_the_graph_sees_lazy_and_relative_imports():
    graph = import_graph()
    assert "ghc_gym.envs.registration" in graph["ghc_gym"]
    assert "ghc_gym.controller.qp" in graph["ghc_gym.controller.base"]


def test_no_import_cycle():
    cycle = find_cycle(import_graph())
    assert cycle is None, " -> ".join(cycle)
