"""The package's import order: every module's imports (top-level, inside functions and under
TYPE_CHECKING alike) go only to its own package or to a lower layer. The order is the README's
layout section; a new upward edge fails here with the file, the line and the edge."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = "egoman_robot"
ROOT = Path(__file__).resolve().parents[1] / PACKAGE

# Lowest first. Packages in one layer are peers: they may not import each other.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("__init__", "errors"),  # the error tree: no project imports
    ("atomic_write", "file_limits", "stop_signals"),  # files written whole; bounded readers; Ctrl-C and SIGTERM
    ("output_paths",),  # output paths checked before the work; a run's files renamed into place together
    ("egoman",),  # EgoMAN's formats, frames, readers, records
    ("robots", "perception"),  # robot specs and kinematic models; depth images and local geometric fits
    ("retarget",),  # camera -> base frame, anchoring, gripper schedule
    ("ik",),  # mink differential IK
    ("timing",),  # TOPPRA, Ruckig, human pacing
    ("plan",),  # pieces -> one timed plan, plan files
    ("sim", "predictor", "lerobot_policies"),  # simulated tasks; the EgoMAN model; our policy types for lerobot
    ("scripted",),  # scripted human demonstrations of a task's interaction
    ("compose",),  # the only place where the stages meet
    ("viz", "envs", "export"),  # recordings and videos; gymnasium; LeRobot datasets
    ("cli",),  # one module per sub-command
)
# Narrower rules inside the order: (importer, imported package) -> the only modules it may use.
NARROW: dict[tuple[str, str], tuple[str, ...]] = {
    ("scripted", "sim"): ("egoman_robot.sim.interface",),  # the Interaction to demonstrate, not the simulators
}
# The predictor knows EgoMAN's formats and nothing of robots, scenes or plans.
ONLY: dict[str, tuple[str, ...]] = {"predictor": ("__init__", "errors", "atomic_write", "file_limits", "egoman")}


def layer_of(package: str) -> int:
    for rank, layer in enumerate(LAYERS):
        if package in layer:
            return rank
    raise KeyError(f"{package!r} is in no layer: add it to LAYERS (and to the README's layout)")


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: Path, root: Path) -> list[tuple[int, str]]:
    """(line, imported module) for every project import in the file, relative ones resolved."""
    module = _module_name(path, root)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            found += ([(node.lineno, target)] if node.module else
                      [(node.lineno, f"{target}.{alias.name}") for alias in node.names])
    return [(line, name) for line, name in found if name == root.name or name.startswith(root.name + ".")]


def _top(module: str) -> str:
    """The first-level package (or root module) of a project module: egoman_robot.sim.x -> sim."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def violations(root: Path = ROOT) -> list[str]:
    """Every import that breaks the order, as 'file:line: importer -> imported (why)'."""
    bad = []
    for path in sorted(root.rglob("*.py")):
        importer = _top(_module_name(path, root))
        for line, target in imports_of(path, root):
            imported = _top(target)
            if imported == importer:
                continue
            where = f"{path.relative_to(root.parent)}:{line}: {importer} -> {target}"
            if importer in ONLY and imported not in ONLY[importer]:
                bad.append(f"{where} ({importer} may import only {', '.join(ONLY[importer])})")
            elif layer_of(imported) > layer_of(importer):
                bad.append(f"{where} (upward: {imported} is above {importer})")
            elif layer_of(imported) == layer_of(importer):
                bad.append(f"{where} (sideways: {importer} and {imported} are peers)")
            elif (importer, imported) in NARROW and not any(
                    target == allowed or target.startswith(allowed + ".") for allowed in NARROW[importer, imported]):
                bad.append(f"{where} ({importer} may use {imported} only through {', '.join(NARROW[importer, imported])})")
    return bad


def test_every_package_has_a_layer():
    packages = {p.name for p in ROOT.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    modules = {p.stem for p in ROOT.glob("*.py")}
    for name in sorted(packages | modules):
        layer_of(name)


def test_imports_follow_the_layer_order():
    assert violations() == []


def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    root = tmp_path / PACKAGE
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    for folder in {p.parent for p in root.rglob("*.py")} | {root}:
        (folder / "__init__.py").touch()
    return root


@pytest.mark.parametrize("files, expected", [
    ({"sim/x.py": "from egoman_robot.compose.episodes import run_episode\n"}, "upward: compose is above sim"),
    ({"robots/x.py": "def f():\n    from egoman_robot.plan import plan_file\n"}, "upward: plan is above robots"),
    ({"envs/x.py": "import egoman_robot.export.writer\n"}, "sideways: envs and export are peers"),
    ({"predictor/x.py": "from egoman_robot.robots.spec import RobotSpec\n"}, "predictor may import only"),
    ({"scripted/x.py": "from egoman_robot.sim.registry import make_task\n"}, "scripted may use sim only through"),
    ({"egoman/sub/x.py": "from ...cli import main\n"}, "upward: cli is above egoman"),
])
def test_the_checker_catches_a_bad_edge(tmp_path, files, expected):
    found = violations(_tree(tmp_path, files))
    assert len(found) == 1 and expected in found[0], found


def test_the_checker_accepts_the_allowed_edges(tmp_path):
    root = _tree(tmp_path, {"compose/x.py": "from egoman_robot.sim.interface import SimTask\n"
                                            "from egoman_robot.predictor import sampling\n",
                            "scripted/x.py": "from egoman_robot.sim.interface import Interaction\n",
                            "cli/x.py": "from . import y\nfrom egoman_robot.export import runner\n"})
    assert violations(root) == []
