"""The layering as a contract: which package may import which, and which modules stay free of ROS.

Read from the ast of every module under ``src/<pkg>/<pkg>/`` (no import runs). Two rules:

- **Layers** (``LAYERS``): a module imports only its own package and packages of lower layers;
  every import counts, at module level or inside a function.
- **Pure modules** (``PURE``): a pure module loads no ROS module (``rclpy``, ``hb_msgs``, any
  rosidl-generated interface package, launch, rosbag2), neither itself nor through the hb_*
  modules it imports, their packages' ``__init__`` included. What a package's ``__getattr__``
  imports (PEP 562, loaded when the name is asked for) is not loaded by importing the package.
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

LAYERS: tuple[tuple[str, frozenset[str]], ...] = (
    ("interfaces and physics", frozenset({"hb_msgs", "hb_model"})),
    ("the rig's logic without ROS", frozenset({"hb_core"})),
    ("ROS plumbing every node shares", frozenset({"hb_common"})),
    ("the nodes and their cores", frozenset({"hb_plant", "hb_controller", "hb_valve_driver", "hb_bag", "hb_console"})),
    ("offline tools on the cores", frozenset({"hb_sysid", "hb_analysis"})),
    ("launch and configuration", frozenset({"hb_bringup"})),
    ("runners that start node processes", frozenset({"hb_experiments"})),
)
"""Lowest first: a package imports only packages of lower layers (docs/architecture.md)."""

PURE_PACKAGES = ("hb_model", "hb_core", "hb_analysis")
"""Every module of these is pure."""

PURE_MODULES = (
    "hb_common.entry", "hb_common.topics",
    "hb_plant.calibration", "hb_plant.command_delay", "hb_plant.config", "hb_plant.hardware_config",
    "hb_plant.io_layout", "hb_plant.io_link", "hb_plant.link_key", "hb_plant.loop_health",
    "hb_plant.rig_emulator", "hb_plant.sent_commands", "hb_plant.simulator", "hb_plant.target_session",
    "hb_plant.timing", "hb_plant.velocity_estimate",
    "hb_controller.allocation", "hb_controller.config", "hb_controller.control_law", "hb_controller.design",
    "hb_controller.design_models", "hb_controller.design_tool", "hb_controller.estimator", "hb_controller.pairing",
    "hb_valve_driver.command_excitation", "hb_valve_driver.config", "hb_valve_driver.inverse_valve",
    "hb_bag.bag", "hb_bag.load_table", "hb_bag.recording", "hb_bag.recovery", "hb_bag.replay",
    "hb_sysid.excitation", "hb_sysid.film_fit", "hb_sysid.film_report", "hb_sysid.identify_film_cli",
    "hb_sysid.identify_valve_cli", "hb_sysid.srivc", "hb_sysid.valve_fit", "hb_sysid.valve_report",
    "hb_sysid.valve_validation",
    "hb_experiments.bag_report", "hb_experiments.commissioning", "hb_experiments.commissioning_report",
    "hb_experiments.sensor_check",
)
"""The pure modules of the packages that also hold nodes."""

ROS_MODULES = frozenset({"rclpy", "hb_msgs", "launch", "launch_ros", "rosbag2_py", "rosidl_runtime_py",
                         "rosidl_parser", "builtin_interfaces", "rosgraph_msgs", "rcl_interfaces", "std_srvs",
                         "lifecycle_msgs", "unique_identifier_msgs", "type_description_interfaces"})
ROS_SUFFIXES = ("_msgs", "_srvs", "_interfaces")
"""Top-level modules that are ROS: named here, or a rosidl-generated interface package by its name."""


def is_ros(top: str) -> bool:
    return top in ROS_MODULES or top.endswith(ROS_SUFFIXES)


@dataclass
class Module:
    name: str
    path: Path
    imports: set[str] = field(default_factory=set)
    """What this module imports anywhere in its code: dotted module names (a name taken from a module: that module)."""
    loads: set[str] = field(default_factory=set)
    """What importing the module or calling its functions imports: ``imports`` less a package's ``__getattr__``."""


def _statements(tree: ast.Module) -> list[tuple[ast.Import | ast.ImportFrom, bool]]:
    """Every import statement with whether it is lazy (in a module-level ``__getattr__``), none under TYPE_CHECKING."""
    found: list[tuple[ast.Import | ast.ImportFrom, bool]] = []

    def walk(node: ast.AST, lazy: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                continue                           # for the type checker only: not imported at run time
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                found.append((child, lazy))
            walk(child, lazy or (node is tree and isinstance(child, ast.FunctionDef) and child.name == "__getattr__"))

    walk(tree, False)
    return found


def _targets(node: ast.Import | ast.ImportFrom, module: str, is_package: bool, known: set[str]) -> list[str]:
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    parts = module.split(".")
    stem = ".".join(parts[: len(parts) - node.level + is_package] + [node.module] if node.module else
                    parts[: len(parts) - node.level + is_package]) if node.level else node.module or ""
    return sorted({f"{stem}.{a.name}" if f"{stem}.{a.name}" in known else stem for a in node.names})


def scan(src: Path) -> dict[str, Module]:
    """Every module under ``src/<pkg>/<pkg>/``, by dotted name, with what it imports."""
    paths = {}
    for path in sorted(src.glob("*/*/**/*.py")):
        rel = path.relative_to(src)
        if rel.parts[0] == rel.parts[1]:           # not src/<pkg>/test/..., src/<pkg>/launch/...
            paths[".".join(rel.parts[1:-1] + (() if path.name == "__init__.py" else (path.stem,)))] = path
    modules = {}
    for name, path in paths.items():
        module = Module(name, path)
        for node, lazy in _statements(ast.parse(path.read_text(), filename=str(path))):
            targets = _targets(node, name, path.name == "__init__.py", set(paths))
            module.imports.update(targets)
            if not lazy:
                module.loads.update(targets)
        modules[name] = module
    return modules


def layer_of(package: str, layers=LAYERS) -> int | None:
    return next((i for i, (_, members) in enumerate(layers) if package in members), None)


def layer_violations(modules: dict[str, Module], layers=LAYERS) -> list[str]:
    """``"importer -> imported"`` for every import of an hb_* or listed package that is not in a lower layer."""
    bad = []
    for module in modules.values():
        own = module.name.split(".")[0]
        for imported in sorted(module.imports):
            top = imported.split(".")[0]
            if top == own or (layer_of(top, layers) is None and not top.startswith("hb_")):
                continue
            mine, theirs = layer_of(own, layers), layer_of(top, layers)
            if mine is None or theirs is None or theirs >= mine:
                bad.append(f"{module.name} -> {imported}")
    return bad


def _packages_on_the_way(name: str) -> list[str]:
    """``a.b.c`` -> ``a``, ``a.b``, ``a.b.c``: importing a module imports each package above it first."""
    parts = name.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts) + 1)]


def ros_path(name: str, modules: dict[str, Module]) -> list[str] | None:
    """The chain of imports by which importing ``name`` loads a ROS module, or None when it loads none."""
    parents: dict[str, str | None] = {name: None}
    for package in _packages_on_the_way(name)[:-1]:
        parents.setdefault(package, name)
    queue = list(parents)
    while queue:
        current = queue.pop(0)
        for imported in sorted(modules[current].loads) if current in modules else []:
            if is_ros(imported.split(".")[0]):
                chain = [current, imported]
                while parents[chain[0]] is not None:
                    chain.insert(0, parents[chain[0]])  # type: ignore[arg-type]
                return chain
            for target in _packages_on_the_way(imported):
                if target in modules and target not in parents:
                    parents[target] = current
                    queue.append(target)
    return None


def declared_pure(modules: dict[str, Module], packages=PURE_PACKAGES, names=PURE_MODULES) -> list[str]:
    return sorted({m for m in modules if m.split(".")[0] in packages} | set(names))


def purity_violations(modules: dict[str, Module], pure: list[str]) -> list[str]:
    """``"a -> b -> rclpy"`` for every declared pure module that loads ROS; a missing module is one too."""
    bad = []
    for name in pure:
        if name not in modules:
            bad.append(f"{name}: no such module")
            continue
        chain = ros_path(name, modules)
        if chain:
            bad.append(" -> ".join(chain))
    return bad


def test_every_package_has_a_layer():
    packages = {p.name for p in (ROOT / "src").iterdir() if (p / "package.xml").exists()}
    assert packages == set().union(*(members for _, members in LAYERS))


@pytest.mark.slow
def test_every_import_points_to_a_lower_layer():
    assert layer_violations(scan(ROOT / "src")) == []


@pytest.mark.slow
def test_the_pure_modules_load_no_ros():
    modules = scan(ROOT / "src")
    pure = declared_pure(modules)
    assert len(pure) > 60
    assert purity_violations(modules, pure) == []


def _tree(tmp_path: Path, files: dict[str, str]) -> dict[str, Module]:
    for rel, text in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    return scan(tmp_path)


LOW_HIGH = (("low", frozenset({"pkg_low"})), ("high", frozenset({"pkg_high"})))


def test_a_planted_upward_import_is_reported_as_exactly_that_arrow(tmp_path):
    modules = _tree(tmp_path, {
        "pkg_low/pkg_low/__init__.py": "",
        "pkg_low/pkg_low/core.py": "import math\n\ndef f():\n    from pkg_high.tool import g\n    return g\n",
        "pkg_high/pkg_high/__init__.py": "",
        "pkg_high/pkg_high/tool.py": "from pkg_low.core import f\nfrom . import other\n",
        "pkg_high/pkg_high/other.py": "",
    })
    assert layer_violations(modules, LOW_HIGH) == ["pkg_low.core -> pkg_high.tool"]


def test_a_package_outside_the_table_is_reported(tmp_path):
    modules = _tree(tmp_path, {"pkg_low/pkg_low/core.py": "import hb_stray\n"})
    assert layer_violations(modules, LOW_HIGH) == ["pkg_low.core -> hb_stray"]


def test_ros_reached_through_a_package_init_makes_a_pure_module_impure(tmp_path):
    modules = _tree(tmp_path, {
        "pkg_low/pkg_low/__init__.py": "",
        "pkg_low/pkg_low/pure.py": "import numpy\nfrom pkg_high.report import r\n",
        "pkg_low/pkg_low/typed.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import rclpy\n",
        "pkg_high/pkg_high/__init__.py": "from pkg_high.node import Node\n",
        "pkg_high/pkg_high/report.py": "",
        "pkg_high/pkg_high/node.py": "def main():\n    from example_interfaces.msg import Int\n",
        "pkg_lazy/pkg_lazy/__init__.py": "def __getattr__(name):\n    from pkg_lazy.node import main\n",
        "pkg_lazy/pkg_lazy/node.py": "import rclpy\n",
        "pkg_lazy/pkg_lazy/report.py": "",
    })
    pure = ["pkg_low.pure", "pkg_low.typed", "pkg_lazy.report", "pkg_lazy.node", "pkg_low.gone"]
    assert purity_violations(modules, pure) == ["pkg_low.pure -> pkg_high -> pkg_high.node -> example_interfaces.msg",
                                                "pkg_lazy.node -> rclpy", "pkg_low.gone: no such module"]


@pytest.mark.slow
@pytest.mark.parametrize("module, absent", [
    ("hb_analysis.paper_claims", ("hb_bringup", "rclpy")),     # it finds rig.yaml through the ament index
    ("hb_experiments.bag_report", ("rclpy", "hb_msgs")),        # the package's API is imported lazily
])
def test_importing_a_pure_module_in_a_fresh_interpreter_loads_none_of(module, absent):
    code = f"import sys, {module}; print(sorted(m for m in sys.modules if m.split('.')[0] in {absent!r}))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert (out.returncode, out.stdout.strip()) == (0, "[]"), out.stderr


PYTHON_PACKAGES = sorted(p.parent.name for p in ROOT.glob("src/*/*/__init__.py")
                         if p.parent.name == p.parent.parent.name)
"""Every Python package of the workspace (all but hb_msgs)."""


@pytest.mark.parametrize("package", PYTHON_PACKAGES)  # 12: every package but hb_msgs
def test_every_name_in_a_packages_all_exists(package):
    init = ROOT / "src" / package / package / "__init__.py"
    declared = [node for node in ast.parse(init.read_text()).body
                if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "__all__" for t in node.targets)]
    assert declared, f"{init}: no __all__"
    module = importlib.import_module(package)
    missing = [name for name in module.__all__
               if not hasattr(module, name) and importlib.util.find_spec(f"{package}.{name}") is None]
    assert missing == [], f"{package}.__all__ names what it does not have"


def _declared_depends(package_xml: Path) -> set[str]:
    import xml.etree.ElementTree as ET
    return {e.text.strip() for e in ET.parse(package_xml).getroot()
            if e.tag.endswith("depend") and e.text}


def undeclared_test_imports(package_dir: Path) -> list[str]:
    """``"test/x.py: name"`` for each hb_* or ROS package a test of the package imports that its
    package.xml does not declare (any ``*depend``), its own package aside."""
    declared = _declared_depends(package_dir / "package.xml") | {package_dir.name}
    missing = set()
    for path in sorted((package_dir / "test").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module] if isinstance(node, ast.ImportFrom) and node.module and not node.level else [])
            for top in {n.split(".")[0] for n in names}:
                if (top.startswith("hb_") or is_ros(top) or top == "ament_index_python") and top not in declared:
                    missing.add(f"test/{path.name}: {top}")
    return sorted(missing)


@pytest.mark.parametrize("package", PYTHON_PACKAGES)
def test_a_packages_tests_import_only_what_its_package_xml_declares(package):
    assert undeclared_test_imports(ROOT / "src" / package) == []


def test_an_undeclared_test_import_is_reported(tmp_path):
    (tmp_path / "test").mkdir()
    (tmp_path / "package.xml").write_text("<package><exec_depend>hb_model</exec_depend>"
                                          "<test_depend>rclpy</test_depend></package>")
    (tmp_path / "test" / "test_x.py").write_text("import numpy, rclpy\nfrom hb_model import bearing\n"
                                                 "def test_y():\n    from hb_bag.bag import read_series\n")
    assert undeclared_test_imports(tmp_path) == ["test/test_x.py: hb_bag"]
