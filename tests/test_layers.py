"""The package's import structure: layers, no cycles, no reaching into another module's privates.

Every ``import`` / ``from ... import`` statement of every module is read with :mod:`ast`,
wherever it stands (module level, inside functions, under ``if TYPE_CHECKING``), relative
imports resolved. The rules:

* (a) nothing outside ``biped_mj/cli/`` imports ``biped_mj.cli`` (or a submodule of it);
* (b) no import cycle between modules. An import names the most specific module it reaches
  (``from biped_mj.suite.kernel import x`` and ``from biped_mj.suite import kernel`` are edges
  to ``biped_mj.suite.kernel``, not to the package), and a package's parent ``__init__`` is
  not an implicit edge: so a package ``__init__`` importing its own submodules is fine, and
  only a submodule importing its package back (``from biped_mj import suite`` inside
  ``suite/env.py``) closes a cycle with it;
* (c) no ``from biped_mj.x import _private`` of another module's underscore-private name, and
  no ``alias._private`` read through an imported module;
* (d) the layers, one direction of imports::

      5  cli
      4  reporting    (reads result files, never simulates)
      3  experiments, suite, gym
      2  learning, control, viz
      1  physics
      0  biped_mj (__init__), errors, files    (usable by all)

  A module may import its own group and any lower layer. Across groups of the same layer
  only these edges exist: control -> learning (the network controllers read trained
  networks), suite -> experiments (the dm_control suite reuses the success test and the
  simulation runner), and gym -> suite and gym -> experiments (the Gymnasium environments
  run the suite's Physics and the success test, and draw from the grids). So learning must
  not import control, viz imports physics and the base modules only (not experiments,
  control or learning), experiments and suite do not import gym, experiments does not import
  suite, and experiments never imports reporting (it writes the files reporting reads).
  Nothing imports upwards. The compiled step loop ``physics.fused_step`` runs the CPG's and
  the success test's kernels, which numba must bind by name: they live in
  ``physics.kernels``, at the bottom of the physics layer, and ``control.cpg`` and
  ``experiments.success`` import them from there;
* (e) ``physics.kernels`` stays at that bottom: its modules import one another,
  ``physics.params`` and the base modules only (``KERNEL_IMPORTS``), so any layer may use
  them.

Every module must belong to a group: a new top-level module has to be placed in a layer here.
The checker runs on a synthetic package too, to show that it reports each kind of violation.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

import biped_mj

PACKAGE = "biped_mj"
BASE_MODULES = {"biped_mj", "biped_mj.errors", "biped_mj.files"}
LAYERS = {"cli": 5, "reporting": 4, "experiments": 3, "suite": 3, "gym": 3, "learning": 2,
          "control": 2, "viz": 2,
          "physics": 1, "base": 0}  # fmt: skip
#: the only imports between different groups of the same layer (importer, imported)
SAME_LAYER_ALLOWED = {("control", "learning"), ("suite", "experiments"), ("gym", "suite"),
                      ("gym", "experiments")}
#: the bottom of the physics layer (rule e) and what it may import besides itself and base
KERNELS = "biped_mj.physics.kernels"
KERNEL_IMPORTS = {"biped_mj.physics.params"}

@dataclass(frozen=True)
class Edge:
    importer: str
    target: str
    file: str
    line: int
    name: str | None = None  # for `from M import name`: the name (None for `import M`)

    def where(self) -> str:
        what = f"{self.target}" if self.name is None else f"{self.target} ({self.name})"
        return f"{self.file}:{self.line}: {self.importer} -> {what}"


def module_files(root: Path, package: str) -> dict[str, Path]:
    """``{module name: file}`` for every .py file of the package under ``root``."""
    out = {}
    pkg_dir = root / package
    for path in sorted(pkg_dir.rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _resolve(importer: str, is_package: bool, level: int, module: str | None) -> str:
    base = importer.split(".") if is_package else importer.split(".")[:-1]
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join(base + ([module] if module else []))


def _known(name: str, modules: dict[str, Path]) -> str | None:
    """The most specific module of the package that ``name`` (a dotted path) lies in."""
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        candidate = ".".join(parts[:k])
        if candidate in modules:
            return candidate
    return None


def collect(root: Path, package: str) -> tuple[dict[str, Path], list[Edge], list[str]]:
    """(modules, import edges inside the package, problems found while reading)."""
    modules = module_files(root, package)
    edges: list[Edge] = []
    problems: list[str] = []
    for mod, path in modules.items():
        rel = str(path.relative_to(root))
        tree = ast.parse(path.read_text(), filename=rel)
        is_package = path.name == "__init__.py"
        module_aliases: dict[str, str] = {}  # local name -> module of the package it binds
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for a in node.names:
                    if a.name != package and not a.name.startswith(package + "."):
                        continue
                    target = _known(a.name, modules)
                    if target != a.name:
                        problems.append(f"{rel}:{node.lineno}: {mod} imports unknown module "
                                        f"{a.name}")  # fmt: skip
                        continue
                    edges.append(Edge(mod, target, rel, node.lineno))
                    if a.asname:
                        module_aliases[a.asname] = target
            elif isinstance(node, ast.ImportFrom):
                src = (_resolve(mod, is_package, node.level, node.module) if node.level
                       else node.module or "")  # fmt: skip
                if src != package and not src.startswith(package + "."):
                    continue
                if src not in modules:
                    problems.append(f"{rel}:{node.lineno}: {mod} imports from unknown module "
                                    f"{src}")  # fmt: skip
                    continue
                for a in node.names:
                    sub = f"{src}.{a.name}"
                    if sub in modules:  # `from pkg import submodule`
                        edges.append(Edge(mod, sub, rel, node.lineno, a.name))
                        module_aliases[a.asname or a.name] = sub
                    else:
                        edges.append(Edge(mod, src, rel, node.lineno, a.name))
        for node in ast.walk(tree):  # `alias._private` through an imported module
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                    and node.value.id in module_aliases and _is_private(node.attr)):  # fmt: skip
                edges.append(Edge(mod, module_aliases[node.value.id], rel, node.lineno,
                                  f".{node.attr}"))  # fmt: skip
    return modules, edges, problems


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def group(module: str) -> str:
    """The layer group of a module: ``base`` or its top-level subpackage (``physics``...)."""
    return "base" if module in BASE_MODULES else module.split(".")[1]


def _within(module: str, pkg: str) -> bool:
    return module == pkg or module.startswith(pkg + ".")


def find_cycles(modules, edges: list[Edge]) -> list[list[Edge]]:
    """The import cycles: for each strongly connected component of more than one module (or
    a module importing itself), the edges inside it."""
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for e in edges:
        graph[e.importer].add(e.target)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    sccs: list[set[str]] = []
    counter = [0]

    def visit(v: str) -> None:  # Tarjan, recursive (the graph is small)
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1 or v in graph[v]:
                sccs.append(comp)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    out = []
    for comp in sccs:
        inside = [e for e in edges if e.importer in comp and e.target in comp]
        out.append(sorted(inside, key=lambda e: (e.file, e.line)))
    return out


def check(root: Path, package: str = PACKAGE) -> list[str]:
    """Every violation of the rules of the module docstring, one line each (with file:line)."""
    modules, edges, problems = collect(root, package)
    out = list(problems)
    cli = f"{package}.cli"
    for m in modules:
        g = group(m)
        if g not in LAYERS:
            out.append(f"{modules[m].relative_to(root)}: module {m} is in no layer (group {g!r})")
    for e in edges:
        gi, gt = group(e.importer), group(e.target)
        if _within(e.target, cli) and not _within(e.importer, cli):
            out.append(f"(a) cli imported from outside cli: {e.where()}")
        if e.name is not None and _is_private(e.name.lstrip(".")) and e.target != e.importer:
            out.append(f"(c) private name of another module: {e.where()}")
        if (_within(e.importer, KERNELS) and gt != "base" and not _within(e.target, KERNELS)
                and e.target not in KERNEL_IMPORTS):  # fmt: skip
            out.append(f"(e) the kernels import above the bottom of physics: {e.where()}")
        if gi == gt or gi not in LAYERS or gt not in LAYERS:
            continue
        if LAYERS[gt] > LAYERS[gi]:
            out.append(f"(d) layer {LAYERS[gi]} ({gi}) imports layer {LAYERS[gt]} ({gt}): "
                       f"{e.where()}")  # fmt: skip
        elif LAYERS[gt] == LAYERS[gi] and (gi, gt) not in SAME_LAYER_ALLOWED:
            out.append(f"(d) {gi} must not import {gt} (same layer {LAYERS[gi]}): {e.where()}")
    for cyc in find_cycles(modules, edges):
        names = sorted({e.importer for e in cyc})
        out.append(f"(b) import cycle between {', '.join(names)}:\n    "
                   + "\n    ".join(e.where() for e in cyc))  # fmt: skip
    return out


# ----------------------------------------------------------------------------- the package


def test_package_imports_follow_the_layers() -> None:
    root = Path(biped_mj.__file__).resolve().parent.parent
    modules, edges, _ = collect(root, PACKAGE)
    # the walk really sees the package (guards against a checker that reads nothing)
    assert {"biped_mj.cli", "biped_mj.physics.params", "biped_mj.control.pipelines"} <= set(modules)
    assert any(e.importer == "biped_mj.control.pipelines" and e.target == "biped_mj.control.network"
               for e in edges)  # a lazy import inside a method  # fmt: skip
    violations = check(root)
    if violations:
        print("import violations:\n" + "\n".join(violations))
    assert not violations, "import violations:\n" + "\n".join(violations)


def test_viz_imports_physics_and_base_only() -> None:
    """The rule the layer table implies for viz, stated on the edges themselves."""
    root = Path(biped_mj.__file__).resolve().parent.parent
    _, edges, _ = collect(root, PACKAGE)
    viz = [e for e in edges if group(e.importer) == "viz"]
    assert viz, "viz imports nothing of the package? the walk is broken"
    bad = [e.where() for e in viz if group(e.target) not in ("viz", "physics", "base")]
    assert not bad, "\n".join(bad)


# ----------------------------------------------------------------------------- the checker


def _write_pkg(root: Path, files: dict[str, str]) -> Path:
    base = {
        "biped_mj/__init__.py": "__version__ = '0'\n",
        "biped_mj/errors.py": "class BipedError(ValueError):\n    pass\n",
        "biped_mj/files.py": "from biped_mj import __version__\nfrom .errors import BipedError\n",
        "biped_mj/cli/__init__.py": "from biped_mj.cli import common\nfrom . import common as c\n",
        "biped_mj/cli/common.py": "from biped_mj.experiments import run\n"
                                  "from biped_mj.reporting import paper\n",
        "biped_mj/reporting/__init__.py": "",
        "biped_mj/reporting/paper.py": "from biped_mj.experiments.run import go\n",
        "biped_mj/experiments/__init__.py": "",
        "biped_mj/experiments/run.py": "from ..control import ctl\nfrom biped_mj.viz import plot\n",
        "biped_mj/suite/__init__.py": "from biped_mj.suite import env\n",
        "biped_mj/suite/env.py": "from biped_mj.experiments.run import go\n",
        "biped_mj/control/__init__.py": "",
        "biped_mj/control/ctl.py": "from biped_mj.learning import nets\nfrom .. import files\n",
        "biped_mj/learning/__init__.py": "",
        "biped_mj/learning/nets.py": "import biped_mj.physics.params\n\n\ndef _helper():\n"
                                     "    pass\n",
        "biped_mj/viz/__init__.py": "",
        "biped_mj/viz/plot.py": "from biped_mj.physics.params import DT\n",
        "biped_mj/physics/__init__.py": "",
        "biped_mj/physics/params.py": "from biped_mj.errors import BipedError\nDT = 1\n_X = 2\n",
        "biped_mj/physics/geo.py": "from . import params\n",
        "biped_mj/physics/kernels/__init__.py": "",
        "biped_mj/physics/kernels/k.py": "from biped_mj.physics.params import DT\n"
                                         "from biped_mj.errors import BipedError\n",
        "biped_mj/physics/kernels/j.py": "from . import k\n",
    }  # fmt: skip
    base.update(files)
    for rel, text in base.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return root


def test_checker_passes_a_clean_synthetic_package(tmp_path) -> None:
    root = _write_pkg(tmp_path, {})
    assert check(root) == []
    _, edges, _ = collect(root, PACKAGE)
    # relative imports resolved (level 1 and 2, from a module and from a package)
    pairs = {(e.importer, e.target) for e in edges}
    assert ("biped_mj.experiments.run", "biped_mj.control.ctl") in pairs
    assert ("biped_mj.control.ctl", "biped_mj.files") in pairs
    assert ("biped_mj.files", "biped_mj.errors") in pairs
    assert ("biped_mj.physics.geo", "biped_mj.physics.params") in pairs
    assert ("biped_mj.cli", "biped_mj.cli.common") in pairs
    assert ("biped_mj.physics.kernels.j", "biped_mj.physics.kernels.k") in pairs


@pytest.mark.parametrize(
    "files, kind, edge",
    [
        # (a) the library imports the command line, inside a function
        ({"biped_mj/experiments/run.py": "def f():\n    from biped_mj.cli.common import x\n"},
         "(a)", "biped_mj.experiments.run -> biped_mj.cli.common"),
        # (b) a cycle through a lazy import
        ({"biped_mj/physics/geo.py": "from . import params\n",
          "biped_mj/physics/params.py": "def f():\n    from biped_mj.physics import geo\n"},
         "(b)", "biped_mj.physics.params -> biped_mj.physics.geo"),
        # (b) a submodule importing its package whose __init__ imports it
        ({"biped_mj/suite/env.py": "from biped_mj import suite\n"},
         "(b)", "biped_mj.suite.env -> biped_mj.suite"),
        # (c) another module's private name, and a private attribute through a module alias
        ({"biped_mj/control/ctl.py": "from biped_mj.learning.nets import _helper\n"},
         "(c)", "biped_mj.control.ctl -> biped_mj.learning.nets (_helper)"),
        ({"biped_mj/viz/plot.py": "from ..physics import params as p\nY = p._X\n"},
         "(c)", "biped_mj.viz.plot -> biped_mj.physics.params (._X)"),
        # (d) a lower layer importing a higher one; the forbidden same-layer edges
        ({"biped_mj/physics/geo.py": "import biped_mj.control.ctl\n"},
         "(d) layer 1 (physics) imports layer 2 (control)", "biped_mj.physics.geo"),
        ({"biped_mj/files.py": "from biped_mj.physics.params import DT\n"},
         "(d) layer 0 (base) imports layer 1", "biped_mj.files"),
        ({"biped_mj/learning/nets.py": "from biped_mj.control import ctl\n"},
         "(d) learning must not import control", "biped_mj.learning.nets"),
        ({"biped_mj/viz/plot.py": "from biped_mj.experiments.run import go\n"},
         "(d) layer 2 (viz) imports layer 3 (experiments)", "biped_mj.viz.plot"),
        ({"biped_mj/viz/plot.py": "from biped_mj.learning.nets import build\n"},
         "(d) viz must not import learning", "biped_mj.viz.plot"),
        ({"biped_mj/experiments/run.py": "from biped_mj.suite.env import x\n"},
         "(d) experiments must not import suite", "biped_mj.experiments.run"),
        ({"biped_mj/experiments/run.py": "def f():\n    from biped_mj.reporting import paper\n"},
         "(d) layer 3 (experiments) imports layer 4 (reporting)", "biped_mj.experiments.run"),
        # (e) the kernels importing physics above params, or a higher layer
        ({"biped_mj/physics/kernels/k.py": "from ..geo import x\n"},
         "(e) the kernels import above", "biped_mj.physics.kernels.k -> biped_mj.physics.geo"),
        ({"biped_mj/physics/kernels/k.py": "def f():\n    import biped_mj.control.ctl\n"},
         "(e) the kernels import above", "biped_mj.physics.kernels.k -> biped_mj.control.ctl"),
        # a module in no layer, an import of a module that does not exist
        ({"biped_mj/extra.py": ""}, "in no layer", "biped_mj.extra"),
        ({"biped_mj/viz/plot.py": "from biped_mj.physics.nope import DT\n"},
         "unknown module", "biped_mj.physics.nope"),
    ],
)
def test_checker_reports_a_violation(tmp_path, files, kind, edge) -> None:
    violations = check(_write_pkg(tmp_path, files))
    assert any(kind in v and edge in v for v in violations), violations
