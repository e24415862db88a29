"""The shape of the product code (``sim``, ``policies``, ``app``): import cycles, the largest modules, the longest functions.

Prints three figures the project's rules are about:

* **import cycles**: the strongly connected groups of two or more modules (or a module importing
  itself) in the graph of every import statement, lazy ones inside functions and type-only ones
  under ``TYPE_CHECKING`` included (the graph is grimp's, the library ``lint-imports`` is built on);
  0 is the goal;
* the **largest modules** of ``app/`` in lines (the rule: none over 450);
* the **longest product functions** in lines, ``def`` to last line (the rule: none over 80),
  leaving out data tables: functions whose lines are mostly multi-line literal dicts, lists, tuples
  or strings.

``--root`` points it at another checkout of the repository, e.g. an older commit:

    .venv/bin/python -m bench.code_shape
    git worktree add /tmp/before 666b2e0 && .venv/bin/python -m bench.code_shape --root /tmp/before
"""

from __future__ import annotations

import argparse
import ast
import sys
from pathlib import Path

import grimp

PACKAGES = ("sim", "policies", "app")
DATA_TABLE_SHARE = 0.6
"""A function is a data table when at least this share of its lines lies inside literals."""
LITERALS = (ast.Dict, ast.List, ast.Tuple, ast.Set, ast.Constant, ast.JoinedStr)


def import_cycles(root: Path) -> list[list[str]]:
    """The import cycles among the modules of :data:`PACKAGES` under ``root``: each a sorted list of
    the modules of one strongly connected group (Tarjan's algorithm, iterative)."""
    sys.path.insert(0, str(root))
    try:
        graph = grimp.build_graph(*PACKAGES, cache_dir=None)
    finally:
        sys.path.remove(str(root))
    edges = {m: sorted(graph.find_modules_directly_imported_by(m)) for m in graph.modules}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups = []
    for start in sorted(edges):
        if start in index:
            continue
        work = [(start, 0)]
        while work:
            node, i = work.pop()
            if i == 0:
                index[node] = low[node] = len(index)
                stack.append(node)
                on_stack.add(node)
            targets = edges.get(node, [])
            if i < len(targets):
                work.append((node, i + 1))
                target = targets[i]
                if target not in index:
                    work.append((target, 0))
                elif target in on_stack:
                    low[node] = min(low[node], index[target])
                continue
            if low[node] == index[node]:
                group = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    group.append(member)
                    if member == node:
                        break
                if len(group) > 1 or node in edges.get(node, []):
                    groups.append(sorted(group))
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[node])
    return sorted(groups)


def module_lines(root: Path, package: str) -> list[tuple[int, str]]:
    """``(lines, path)`` of every module of ``package``, longest first."""
    files = sorted((root / package).rglob("*.py"))
    return sorted(((len(f.read_text().splitlines()), str(f.relative_to(root))) for f in files), reverse=True)


def _literal_lines(node: ast.AST) -> set[int]:
    """The lines of ``node`` inside literals of three lines or more (a one-line tuple argument is code)."""
    lines: set[int] = set()
    for child in ast.walk(node):
        if isinstance(child, LITERALS) and child.end_lineno - child.lineno >= 2:
            lines.update(range(child.lineno, child.end_lineno + 1))
    return lines


def function_lines(root: Path) -> list[tuple[int, str]]:
    """``(lines, "path:line name")`` of every product function that is not a data table, longest first."""
    found = []
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            tree = ast.parse(path.read_text(), str(path))
            for node in ast.walk(tree):
                if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                    continue
                span = node.end_lineno - node.lineno + 1
                body = node.body[1:] if ast.get_docstring(node) is not None else node.body
                literal = set().union(*(_literal_lines(s) for s in body)) if body else set()
                if len(literal) >= DATA_TABLE_SHARE * span:
                    continue
                found.append((span, f"{path.relative_to(root)}:{node.lineno} {node.name}"))
    return sorted(found, reverse=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, default=Path(__file__).resolve().parents[1], help="repository checkout")
    parser.add_argument("--top", type=int, default=5, help="how many modules and functions to list")
    args = parser.parse_args(argv)
    root = args.root.resolve()
    cycles = import_cycles(root)
    print(f"{root}: import cycles among {', '.join(PACKAGES)} modules: {len(cycles)}")
    for group in cycles:
        print("  " + " <-> ".join(group))
    modules = module_lines(root, "app")
    print(f"largest modules in app/ ({sum(1 for n, _ in modules if n > 450)} over 450 lines):")
    for n, name in modules[: args.top]:
        print(f"  {n:5d}  {name}")
    functions = function_lines(root)
    print(f"longest product functions ({sum(1 for n, _ in functions if n > 80)} over 80 lines, data tables aside):")
    for n, name in functions[: args.top]:
        print(f"  {n:5d}  {name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
