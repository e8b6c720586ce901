"""The house rules, checked: imports go one way along the data flow, and the default path of
``comfusion run`` imports no scipy (its import costs more than the whole computation)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "comfusion"
# Each room and the rooms it may import (besides itself). Left to right along the data flow.
ALLOWED = {
    "errors": set(),
    "_shared": set(),
    "options": {"errors"},
    "io": {"errors", "_shared", "options"},
    "body": {"errors", "_shared", "options", "io"},
    "plates": {"errors", "_shared", "options", "io"},
    "fusion": {"errors", "_shared", "options", "plates"},
    "events": {"errors", "_shared", "options", "io", "plates"},
    "pipeline": {"errors", "_shared", "options", "io", "body", "plates", "fusion", "events"},
    "results": {"errors", "_shared", "options", "io", "plates", "pipeline", "events"},
    "sim": {"errors", "_shared", "options", "body"},
    "study": {"errors", "_shared", "options", "plates", "fusion", "pipeline", "sim", "events"},
    "app": {
        "errors",
        "_shared",
        "options",
        "io",
        "body",
        "plates",
        "fusion",
        "pipeline",
        "results",
        "sim",
        "study",
        "events",
    },
}


def _room(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _imports(path: Path) -> set[str]:
    """Every comfusion module ``path`` imports (anywhere in the file), as dotted names."""
    name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    package = package.removesuffix(".__init__")
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.startswith("comfusion"):
                found.add(target)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("comfusion"))
    return found


def test_imports_go_one_way():
    wrong = []
    for path in PACKAGE.rglob("*.py"):
        module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        room = _room(module)
        if room in ("__init__", "__main__", "anthropometry"):
            continue
        for target in _imports(path):
            other = _room(target)
            if other not in (room, "__init__") and other not in ALLOWED[room]:
                wrong.append(f"{module} imports {target}")
    assert wrong == []


def test_every_room_is_declared():
    rooms = {p.stem for p in PACKAGE.glob("*.py")} | {
        p.name for p in PACKAGE.iterdir() if p.is_dir()
    }
    rooms -= {"__init__", "__main__", "__pycache__"}
    assert rooms == set(ALLOWED)


@pytest.mark.slow
def test_the_default_path_imports_no_scipy(tmp_path):
    trial = ROOT / "sample_data" / "treadmill_walk.c3d"
    code = (
        "import sys, warnings, comfusion\n"
        "warnings.simplefilter('ignore')\n"
        f"r = comfusion.estimate({str(trial)!r})\n"
        f"comfusion.write_estimate(r, {str(tmp_path / 'out.com.csv')!r}, 'csv', 'x')\n"
        "print(sorted({m.split('.')[0] for m in sys.modules} & {'scipy', 'pandas', 'h5py'}))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"
