"""Checks of steerlab's package layout that a future change can break (fast: ``ast`` and
``tokenize`` over the source files, nothing is imported).

- at most 10 ``.py`` files at the top of ``steerlab/`` (the thin commands, ``errors.py``,
  ``__init__.py``); the library lives in sub-packages;
- no file under ``steerlab/`` over 500 lines;
- no import cycle between steerlab modules;
- every import points down the layer order of ``docs/architecture.md`` (section "Layers");
- no function under ``steerlab/`` over 80 lines;
- a function-level import of a steerlab module has a comment saying why.

The import graph
    Nodes are steerlab modules by dotted name; a package is its ``__init__.py``
    (``steerlab.sim`` is ``steerlab/sim/__init__.py``). Every ``import`` / ``from ... import``
    of a steerlab module is an edge from the module whose file holds the statement, wherever
    the statement is: module level, class body, function body, under ``if`` or ``try`` (a
    function-level import defers a cycle, it does not remove it). Targets:

    - ``import steerlab.a.b`` (also ``as m``): ``steerlab.a.b``;
    - ``from steerlab.a import b``: ``steerlab.a.b`` where that is a module or a package, else
      ``steerlab.a`` (``b`` is then a name defined in ``a``'s ``__init__``); relative imports
      are resolved against the importing file's package first;
    - importing ``steerlab.a.b`` first runs the ``__init__`` of every package that encloses
      it (``steerlab.a``), so that is an edge as well -- except to the packages that enclose
      the importer itself (and to a package from its own ``__init__``): Python has already
      started those before the importer runs, so they cannot be what the import waits for.
      Hence a package ``__init__`` that re-exports its submodules is not in a cycle with a
      submodule that imports a sibling, by ``from steerlab.sim import road`` or by
      ``from steerlab.sim.road import Road``: both are edges to ``steerlab.sim.road`` only.
      But ``from steerlab.sim import SimConfig`` in ``steerlab/sim/world.py`` is an edge to
      ``steerlab.sim`` itself, a real cycle (world would read a half-initialised package);
    - the root package ``steerlab`` encloses everything and is only a target when it is
      imported by name (``from steerlab import something_in___init__``);
    - imports under ``if TYPE_CHECKING:`` never run and are not edges.

Function-level imports
    An ``import`` of a steerlab module inside a function (at any depth; a class body runs at
    import time and counts as module level) needs a comment on one of its lines or on the
    line directly above it; a comment line above a run of import statements (one right after
    the other) covers the whole run. A comment that is only a pragma (``# noqa: ...``,
    ``# type: ignore``) says nothing and does not count.
"""

from __future__ import annotations

import ast
import functools
import io
import re
import tokenize
from collections import deque
from dataclasses import dataclass
from pathlib import Path

PACKAGE = "steerlab"
SOURCE_ROOT = Path(__file__).resolve().parents[1]
MAX_TOP_LEVEL_FILES = 11  # __init__, errors and the nine commands
MAX_LINES = 500
MAX_FUNCTION_LINES = 80
ARCHITECTURE = SOURCE_ROOT / "docs" / "architecture.md"
#: the layer table's name for the thin command modules at the top of ``steerlab/``
COMMANDS = "commands"
_PRAGMA = re.compile(r"(noqa(:\s*[\w, ]+)?|type:\s*ignore(\[[^\]]*\])?|pragma:.*|fmt:.*|isort:.*)")


@dataclass(frozen=True)
class Edge:
    """``source`` imports ``target``: the statement ``node`` at ``path:line``."""

    source: str
    target: str
    path: Path
    line: int
    in_function: bool
    node: ast.stmt


@dataclass
class Tree:
    """The modules of one package tree: dotted name -> file, and which names are packages."""

    files: dict[str, Path]
    packages: set[str]

    @classmethod
    def scan(cls, root: Path, package: str = PACKAGE) -> Tree:
        files, packages = {}, set()
        for path in sorted((root / package).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            if "__pycache__" in parts:
                continue
            if parts[-1] == "__init__":
                parts = parts[:-1]
                packages.add(".".join(parts))
            files[".".join(parts)] = path
        return cls(files, packages)


@functools.cache
def _parsed(path: Path, stamp: tuple[int, int]) -> tuple[str, ast.Module]:
    source = path.read_text(encoding="utf-8")
    return source, ast.parse(source, filename=str(path))


def _read(path: Path) -> tuple[str, ast.Module]:
    """Source and syntax tree of ``path``, parsed once per version of the file."""
    st = path.stat()
    return _parsed(path, (st.st_mtime_ns, st.st_size))


def _ancestors(name: str) -> list[str]:
    parts = name.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(tree: ast.Module):
    """``(statement, in_function)`` for every import statement that can run."""
    stack = [(node, False) for node in reversed(tree.body)]
    while stack:
        node, in_function = stack.pop()
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node, in_function
            continue
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            children = node.orelse
        else:
            children = list(ast.iter_child_nodes(node))
        inner = in_function or isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
        stack.extend((child, inner) for child in reversed(children))


def _targets(tree: Tree, module: str, node: ast.Import | ast.ImportFrom) -> set[str]:
    """The steerlab modules ``node`` (in ``module``) names explicitly."""
    if isinstance(node, ast.Import):
        names = [alias.name for alias in node.names]
        return {n for n in names if n in tree.files}
    base = node.module or ""
    if node.level:
        package = module if module in tree.packages else module.rpartition(".")[0]
        parts = package.split(".")
        parts = parts[: len(parts) - (node.level - 1)]
        base = ".".join([*parts, base] if base else parts)
    out = set()
    for alias in node.names:
        sub = f"{base}.{alias.name}"
        if sub in tree.files:
            out.add(sub)
        elif base in tree.files:
            out.add(base)
    return out


def import_edges(root: Path, package: str = PACKAGE) -> tuple[list[Edge], Tree]:
    """Every edge of the import graph of ``root/package`` (see the module docstring)."""
    tree = Tree.scan(root, package)
    edges = []
    for module, path in tree.files.items():
        started = set(_ancestors(module)) | {module}
        for node, in_function in _imports(_read(path)[1]):
            for target in _targets(tree, module, node):
                implicit = [a for a in _ancestors(target)[1:] if a in tree.files]
                for t in {target, *(a for a in implicit if a not in started)} - {module}:
                    edges.append(Edge(module, t, path, node.lineno, in_function, node))
    return edges, tree


def find_cycles(edges: list[Edge]) -> list[list[str]]:
    """One shortest cycle per strongly connected component of more than one module."""
    graph: dict[str, set[str]] = {}
    for e in edges:
        graph.setdefault(e.source, set()).add(e.target)
        graph.setdefault(e.target, set())
    index, low, on_stack, stack, components = {}, {}, set(), [], []

    def connect(v: str) -> None:  # Tarjan's algorithm (the graph has ~100 nodes)
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                components.append(component)

    for v in sorted(graph):
        if v not in index:
            connect(v)
    cycles = []
    for component in components:
        start = min(component)
        parent, todo = {start: None}, deque([start])
        while todo:  # breadth-first: the shortest way from start back to start
            v = todo.popleft()
            if start in graph[v]:
                path = [v]
                while parent[path[-1]] is not None:
                    path.append(parent[path[-1]])
                cycles.append([*reversed(path), start])
                break
            for w in sorted(graph[v] & component):
                if w not in parent:
                    parent[w] = v
                    todo.append(w)
    return sorted(cycles)


def _describe(cycle: list[str], edges: list[Edge], root: Path) -> str:
    where = {}
    for e in edges:
        where.setdefault((e.source, e.target), e)
    steps = []
    for a, b in zip(cycle, cycle[1:], strict=False):
        e = where[(a, b)]
        kind = " (in a function)" if e.in_function else ""
        steps.append(f"    {a} -> {b}   [{e.path.relative_to(root)}:{e.line}{kind}]")
    return " -> ".join(cycle) + "\n" + "\n".join(steps)


def _comment_lines(source: str) -> tuple[dict[int, str], set[int]]:
    """Comment text by line, and the lines that hold nothing but a comment."""
    comments, code = {}, set()
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            comments[tok.start[0]] = tok.string
        elif tok.type not in (tokenize.NL, tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT):
            code.update(range(tok.start[0], tok.end[0] + 1))
    alone = {line for line in comments if line not in code}
    return comments, alone


def _says_why(comment: str | None) -> bool:
    text = _PRAGMA.sub("", (comment or "").lstrip("#"))
    return len(re.findall(r"[A-Za-z]{2,}", text)) >= 2


def _commented_above(first: int, comments: dict, alone: set, starts: dict) -> bool:
    """A comment saying why on the line above ``first``, or above the run of import
    statements that ends there (``starts``: last line of an import -> its first line)."""
    above = first - 1
    if above in alone:
        return _says_why(comments[above])
    return above in starts and _commented_above(starts[above], comments, alone, starts)


def uncommented_function_imports(root: Path, package: str = PACKAGE) -> list[str]:
    """``file:line: statement`` for each function-level steerlab import without a comment."""
    edges, _ = import_edges(root, package)
    by_file: dict[Path, list[ast.stmt]] = {}
    for e in edges:
        if e.in_function and e.node not in by_file.setdefault(e.path, []):
            by_file[e.path].append(e.node)
    offenders = []
    for path, nodes in sorted(by_file.items()):
        source, syntax = _read(path)
        comments, alone = _comment_lines(source)
        starts = {}  # last line of an import statement -> its first line
        for node, _ in _imports(syntax):
            starts[node.end_lineno] = node.lineno
        for node in sorted(nodes, key=lambda n: n.lineno):
            own = range(node.lineno, node.end_lineno + 1)
            if any(_says_why(comments.get(i)) for i in own) or _commented_above(
                node.lineno, comments, alone, starts
            ):
                continue
            text = ast.get_source_segment(source, node) or ""
            offenders.append(f"{path.relative_to(root)}:{node.lineno}: {' '.join(text.split())}")
    return offenders


# ------------------------------------------------------------------ layers
def read_layers(markdown: str) -> dict[str, int]:
    """Unit -> layer from the ``text`` block of the section "## Layers" of the architecture
    page: lines ``<layer>  <unit> <unit> ...  (comment)``. A unit is a sub-package's name
    (``sim``), ``errors``, ``steerlab`` (the root package) or ``commands``."""
    section = markdown.split("## Layers", 1)[1]
    block = section.split("```text", 1)[1].split("```", 1)[0]
    layers: dict[str, int] = {}
    for line in block.splitlines():
        m = re.match(r"\s*(\d+)\s+([^(]+)", line)
        if not m:
            continue
        for unit in m.group(2).split():
            assert unit not in layers, f"{unit} is on two layers of the architecture page"
            layers[unit] = int(m.group(1))
    return layers


def unit_of(module: str, tree: Tree) -> str:
    """The layer table's unit of a dotted module name."""
    parts = module.split(".")
    if len(parts) == 1:
        return PACKAGE
    if f"{PACKAGE}.{parts[1]}" in tree.packages:
        return parts[1]
    return "errors" if parts[1] == "errors" else COMMANDS


def layer_violations(root: Path, layers: dict[str, int], package: str = PACKAGE) -> list[str]:
    """``file:line: a (layer i) imports b (layer j)`` for every import that does not point to
    a lower layer (or within its own unit), and ``unit: on no layer`` for unplaced units."""
    edges, tree = import_edges(root, package)
    units = {unit_of(m, tree) for m in tree.files}
    out = [f"{u}: on no layer of docs/architecture.md" for u in sorted(units - set(layers))]
    for e in edges:
        a, b = unit_of(e.source, tree), unit_of(e.target, tree)
        if a == b or a not in layers or b not in layers or layers[b] < layers[a]:
            continue
        where = "up" if layers[b] > layers[a] else "sideways"
        out.append(
            f"{e.path.relative_to(root)}:{e.line}: {e.source} (layer {layers[a]}, {a}) imports "
            f"{e.target} (layer {layers[b]}, {b}): {where}"
        )
    return sorted(set(out))


#: the third-party packages of the command line, and where in ``steerlab/`` they may be imported:
#: ``cli/``, the commands, the compatibility module, the Hydra sweeper plugin (``search/``) and
#: the root package (``__init__``: the config resolvers; ``errors``: an unset ``???`` option)
CONFIG_PACKAGES = ("omegaconf", "hydra")
CONFIG_HOMES = ("cli", COMMANDS, "compat", "search", "steerlab", "errors")


def config_imports(root: Path, package: str = PACKAGE) -> list[str]:
    """``path:line module`` of each import of ``CONFIG_PACKAGES`` outside ``CONFIG_HOMES``
    (the library below the command line takes values, never a composed config)."""
    tree, out = Tree.scan(root, package), []
    for module, path in tree.files.items():
        if unit_of(module, tree) in CONFIG_HOMES:
            continue
        for node, _ in _imports(_read(path)[1]):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                names = [node.module] if node.level == 0 and node.module else []
            out += [
                f"{path.relative_to(root)}:{node.lineno} {name}"
                for name in names
                if name.split(".")[0] in CONFIG_PACKAGES
            ]
    return out


def long_functions(root: Path, limit: int = MAX_FUNCTION_LINES) -> list[str]:
    """``file:line name: N lines`` for every function (or method) over ``limit`` lines."""
    out = []
    for path in sorted((root / PACKAGE).rglob("*.py")):
        for node in ast.walk(_read(path)[1]):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > limit:
                    out.append(f"{path.relative_to(root)}:{node.lineno} {node.name}: {n} lines")
    return out


# ------------------------------------------------------------------ the checks on steerlab
def test_few_files_at_the_top_of_the_package():
    top = sorted(p.name for p in (SOURCE_ROOT / PACKAGE).glob("*.py"))
    assert len(top) <= MAX_TOP_LEVEL_FILES, (
        f"{len(top)} .py files at the top of steerlab/ (at most {MAX_TOP_LEVEL_FILES}; "
        f"move library code into a sub-package): {', '.join(top)}"
    )


def test_no_file_over_500_lines():
    offenders = []
    for path in sorted((SOURCE_ROOT / PACKAGE).rglob("*")):
        if not path.is_file() or "__pycache__" in path.parts:
            continue
        try:
            n = len(path.read_text(encoding="utf-8").splitlines())
        except UnicodeDecodeError:  # a binary file has no lines to count
            continue
        if n > MAX_LINES:
            offenders.append(f"{path.relative_to(SOURCE_ROOT)}: {n} lines")
    assert not offenders, f"files over {MAX_LINES} lines:\n" + "\n".join(offenders)


def test_no_import_cycle_between_steerlab_modules():
    edges, _ = import_edges(SOURCE_ROOT)
    cycles = find_cycles(edges)
    text = "\n".join(_describe(c, edges, SOURCE_ROOT) for c in cycles)
    assert not cycles, f"{len(cycles)} import cycle(s) between steerlab modules:\n{text}"


def test_every_import_points_down_the_layer_order():
    layers = read_layers(ARCHITECTURE.read_text(encoding="utf-8"))
    offenders = layer_violations(SOURCE_ROOT, layers)
    assert not offenders, (
        "imports against the layer order of docs/architecture.md (a module imports its own "
        "package and lower layers only):\n" + "\n".join(offenders)
    )


def test_the_architecture_page_names_every_module():
    """Each module of ``steerlab/`` has its line in "## The modules" of the architecture page
    (named by its path below ``steerlab/``, or by its file name inside its package's entry)."""
    text = ARCHITECTURE.read_text(encoding="utf-8")
    section = text.split("## The modules", 1)[1].split("\n## ", 1)[0]
    named = set(re.findall(r"`([\w/]+\.py)`", section))
    missing = []
    for path in sorted((SOURCE_ROOT / PACKAGE).rglob("*.py")):
        rel = path.relative_to(SOURCE_ROOT / PACKAGE).as_posix()
        if path.name == "__init__.py" and rel != "__init__.py":
            continue  # a package's face: its modules have the lines
        inner = rel.split("/", 1)[1] if "/" in rel else rel  # readers/folder.py in data/
        if rel not in named and inner not in named and path.name not in named:
            missing.append(rel)
    assert not missing, (
        "modules without a line in docs/architecture.md, section 'The modules': "
        + ", ".join(missing)
    )


def test_omegaconf_and_hydra_only_at_the_command_line():
    offenders = config_imports(SOURCE_ROOT)
    assert not offenders, (
        "omegaconf/hydra imported below the command line (only in "
        + ", ".join(CONFIG_HOMES)
        + "):\n"
        + "\n".join(offenders)
    )


def test_the_config_import_checker_finds_omegaconf_below_the_command_line(tmp_path):
    root = _write(
        tmp_path,
        {
            "steerlab/__init__.py": "from omegaconf import OmegaConf\n",
            "steerlab/train.py": "import hydra\n",
            "steerlab/cli/__init__.py": "",
            "steerlab/cli/plan.py": "from omegaconf import DictConfig\n",
            "steerlab/training/__init__.py": "",
            "steerlab/training/run.py": "def f():\n    from hydra.utils import instantiate\n",
            "steerlab/runs/__init__.py": "import omegaconf.errors\n",
        },
    )
    assert config_imports(root) == [
        "steerlab/runs/__init__.py:1 omegaconf.errors",
        "steerlab/training/run.py:2 hydra.utils",
    ]


def test_no_function_over_80_lines():
    offenders = long_functions(SOURCE_ROOT)
    assert not offenders, f"functions over {MAX_FUNCTION_LINES} lines:\n" + "\n".join(offenders)


def test_function_level_imports_of_steerlab_say_why():
    offenders = uncommented_function_imports(SOURCE_ROOT)
    assert not offenders, (
        "function-level imports of steerlab modules without a comment saying why (move them to "
        "the top of the file, or say why on the same line or the line above):\n"
        + "\n".join(offenders)
    )


# ------------------------------------------------------------------ the checker itself
def _write(root: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root


def _pairs(edges: list[Edge]) -> set[tuple[str, str]]:
    return {(e.source, e.target) for e in edges}


def test_reexporting_init_and_sibling_imports_are_no_cycle(tmp_path):
    root = _write(
        tmp_path,
        {
            "steerlab/__init__.py": "",
            "steerlab/sim/__init__.py": (
                "from steerlab.sim.a import A\nfrom steerlab.sim.b import B\n"
            ),
            "steerlab/sim/a.py": "A = 1\n",
            "steerlab/sim/b.py": (
                "from steerlab.sim import a\nfrom steerlab.sim.a import A\nB = 2\n"
            ),
            "steerlab/other.py": "from steerlab.sim.a import A\n",
        },
    )
    edges, _ = import_edges(root)
    assert _pairs(edges) == {
        ("steerlab.sim", "steerlab.sim.a"),
        ("steerlab.sim", "steerlab.sim.b"),
        ("steerlab.sim.b", "steerlab.sim.a"),
        ("steerlab.other", "steerlab.sim.a"),
        ("steerlab.other", "steerlab.sim"),  # importing sim.a runs sim/__init__ first
    }
    assert find_cycles(edges) == []


def test_a_submodule_reading_its_own_package_init_is_a_cycle(tmp_path):
    root = _write(
        tmp_path,
        {
            "steerlab/__init__.py": "",
            "steerlab/sim/__init__.py": "from steerlab.sim.world import World\nX = 1\n",
            "steerlab/sim/world.py": "from steerlab.sim import X\nWorld = X\n",
        },
    )
    edges, _ = import_edges(root)
    assert find_cycles(edges) == [["steerlab.sim", "steerlab.sim.world", "steerlab.sim"]]


def test_cycles_through_functions_relative_imports_and_package_inits_are_found(tmp_path):
    root = _write(
        tmp_path,
        {
            "steerlab/__init__.py": "",
            "steerlab/data/__init__.py": "",
            "steerlab/data/sources.py": "def f():\n    from steerlab.sim.config import C\n",
            "steerlab/sim/__init__.py": "from .gen import G\n",
            "steerlab/sim/config.py": "C = 1\n",
            "steerlab/sim/gen.py": "from ..data import sources\nG = 1\n",
            "steerlab/typed.py": (
                "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                "    from steerlab.sim import G\nelse:\n    import steerlab.sim.config\n"
            ),
        },
    )
    edges, _ = import_edges(root)
    pairs = _pairs(edges)
    assert ("steerlab.typed", "steerlab.sim.config") in pairs
    assert ("steerlab.typed", "steerlab.sim.gen") not in pairs  # only under TYPE_CHECKING
    assert ("steerlab.sim.gen", "steerlab.data.sources") in pairs
    assert find_cycles(edges) == [
        ["steerlab.data.sources", "steerlab.sim", "steerlab.sim.gen", "steerlab.data.sources"]
    ]
    message = _describe(find_cycles(edges)[0], edges, root)
    assert "steerlab/data/sources.py:2 (in a function)" in message


def test_function_level_imports_need_a_comment(tmp_path):
    root = _write(
        tmp_path,
        {
            "steerlab/__init__.py": "",
            "steerlab/m.py": "X = 1\n",
            "steerlab/n.py": (
                "import json\n"
                "def bare():\n    from steerlab.m import X\n"
                "def same_line():\n    from steerlab.m import X  # cycle: m imports n\n"
                "def above():\n    # torch is slow to import; only export needs it\n"
                "    from steerlab import m\n    import steerlab.m\n"
                "def pragma_only():\n    from steerlab.m import X  # noqa: PLC0415\n"
                "def after_a_gap():\n    # a reason for something else\n    y = 1\n"
                "    from steerlab.m import (\n        X,\n    )\n"
                "def not_steerlab():\n    import json\n"
                "class K:\n    from steerlab.m import X\n"
            ),
        },
    )
    assert uncommented_function_imports(root) == [
        "steerlab/n.py:3: from steerlab.m import X",
        "steerlab/n.py:11: from steerlab.m import X",
        "steerlab/n.py:15: from steerlab.m import ( X, )",
    ]


def test_the_layer_checker_finds_up_and_sideways_imports_and_unplaced_packages(tmp_path):
    root = _write(
        tmp_path,
        {
            "steerlab/__init__.py": "X = 1\n",
            "steerlab/errors.py": "",
            "steerlab/train.py": "from steerlab.sim.world import W\n",
            "steerlab/data/__init__.py": "",
            "steerlab/data/cache.py": "from steerlab import X\nimport steerlab.errors\n",
            "steerlab/data/reader.py": "def f():\n    from steerlab.sim.world import W  # up\n",
            "steerlab/models/__init__.py": "",
            "steerlab/models/net.py": "from steerlab.data.cache import X\n",
            "steerlab/sim/__init__.py": "",
            "steerlab/sim/world.py": "from steerlab.data.cache import X\nW = 1\n",
            "steerlab/extra/__init__.py": "",
        },
    )
    text = (
        "## Layers\n\n```text\nlayer  packages\n  3    commands\n  2    sim\n"
        "  1    data models   (a comment)\n  0    steerlab errors\n```\n"
    )
    layers = read_layers(text)
    assert layers == {"commands": 3, "sim": 2, "data": 1, "models": 1, "steerlab": 0, "errors": 0}
    found = layer_violations(root, layers)
    assert found == [
        "extra: on no layer of docs/architecture.md",
        "steerlab/data/reader.py:2: steerlab.data.reader (layer 1, data) imports "
        "steerlab.sim (layer 2, sim): up",
        "steerlab/data/reader.py:2: steerlab.data.reader (layer 1, data) imports "
        "steerlab.sim.world (layer 2, sim): up",
        "steerlab/models/net.py:1: steerlab.models.net (layer 1, models) imports "
        "steerlab.data (layer 1, data): sideways",
        "steerlab/models/net.py:1: steerlab.models.net (layer 1, models) imports "
        "steerlab.data.cache (layer 1, data): sideways",
    ]


def test_the_function_length_checker_counts_def_to_last_line(tmp_path):
    def body(n: int, indent: str) -> str:
        return "".join(f"{indent}x{i} = {i}\n" for i in range(n))

    eighty = "def fits():\n" + body(79, "    ")  # the def line and 79 more: 80 lines
    eighty_one = "class K:\n    def too_long(self):\n" + body(80, "        ")
    root = _write(tmp_path, {"steerlab/__init__.py": "", "steerlab/m.py": eighty + eighty_one})
    assert long_functions(root) == ["steerlab/m.py:82 too_long: 81 lines"]
