"""The layering promises, checked on the source: only a HAL base class calls its backend's raw hooks,
and the packages import only what their layer allows (the contracts are in .importlinter)."""

from __future__ import annotations

import ast
import configparser
import os
import re
import shutil
import subprocess
import sys
from functools import cache
from pathlib import Path

import pytest

import robot_hal.devices as devices
import robot_hal.robot as robot

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("robot_hal", "backends", "devlearn", "calibration")
BASE_CLASSES = (devices.JointGroup, devices.StereoHead, devices.Arm, devices.WheelBase, devices.Playground,
                devices.Oracle, robot.Robot)
KNOWN: dict[str, str] = {}  # module -> why it may still call a hook from outside (none now)


KNOWN_BROKEN: dict[str, str] = {}  # contract -> why it does not hold yet (none now)


def hook_names() -> set[str]:
    """Every ``_name`` the base classes define: the raw hooks a backend overrides and the private
    helpers around them. None of them is anyone else's to call."""
    return {name for cls in BASE_CLASSES for name in vars(cls) if name.startswith("_") and not name.startswith("__")}


HOOKS = hook_names()


def _own(node: ast.expr) -> bool:
    """``self.x``, ``cls.x`` and ``super().x`` are the object's own; anything else is another's."""
    if isinstance(node, ast.Name):
        return node.id in ("self", "cls")
    return isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "super"


def foreign_hook_calls(source: str) -> list[str]:
    """``line: call`` for every call of a hook on an object other than self, cls or super()."""
    return [f"{node.lineno}: {ast.unparse(node.func)}()" for node in ast.walk(ast.parse(source))
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
            and node.func.attr in HOOKS and not _own(node.func.value)]


def modules() -> list:
    out = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            marks = [pytest.mark.xfail(reason=KNOWN[rel], strict=False)] if rel in KNOWN else []
            out.append(pytest.param(path, id=rel, marks=marks))
    return out


def test_the_hook_list_is_the_documented_one():
    documented = {"_read_positions", "_write_goals", "_set_effort", "_capture", "_tactile", "_write_velocities",
                  "_read_odometry", "_service", "_connect", "_enable", "_disable", "_close"}
    assert documented <= HOOKS


def test_the_walker_finds_a_foreign_hook_call():
    source = ("def f(self, robot):\n    robot.arm._write_goals({})\n    self._write_goals({})\n"
              "    super()._service()\n    self.base._service()\n    robot.arm.command({})\n")
    assert foreign_hook_calls(source) == ["2: robot.arm._write_goals()", "5: self.base._service()"]


@pytest.mark.parametrize("path", modules())
def test_only_base_classes_call_hooks(path):
    calls = foreign_hook_calls(path.read_text())
    assert not calls, f"{path.relative_to(ROOT)}: a raw hook called from outside its base class (use the " \
        "public, clamped API):\n" + "\n".join(calls)


def contract_ids() -> list:
    config = configparser.ConfigParser()
    config.read(ROOT / ".importlinter")
    ids = [s.split(":", 2)[2] for s in config.sections() if s.startswith("importlinter:contract:")]
    return [pytest.param(i, marks=[pytest.mark.xfail(reason=KNOWN_BROKEN[i], strict=False)] if i in KNOWN_BROKEN
                         else []) for i in ids]


@cache
def lint_imports() -> str:
    """lint-imports' report over every contract (one run: the import graph is built once)."""
    exe = shutil.which("lint-imports", path=str(Path(sys.executable).parent)) or shutil.which("lint-imports")
    if exe is None:
        pytest.skip("import-linter is not installed (pip install -e '.[test]')")
    done = subprocess.run([exe, "--no-cache", str(ROOT / ".importlinter")], cwd=ROOT, capture_output=True,
                          text=True, timeout=120, env={**os.environ, "COLUMNS": "500"})  # no wrapped names
    return done.stdout + done.stderr


@pytest.mark.parametrize("contract", contract_ids())
def test_import_contract(contract):
    config = configparser.ConfigParser()
    config.read(ROOT / ".importlinter")
    name = config[f"importlinter:contract:{contract}"]["name"]
    report = lint_imports()
    verdict = re.search(re.escape(name) + r" (KEPT|BROKEN)", report)
    assert verdict is not None, f"lint-imports did not check contract {contract!r}:\n{report}"
    assert verdict.group(1) == "KEPT", report


# -- no module imported by a string -------------------------------------------------------------
STRING_IMPORTS = {"import_module", "__import__"}


def string_imports(source: str) -> list[str]:
    """``line: call`` for every ``importlib.import_module(...)`` or ``__import__(...)``: an import that
    neither import-linter nor a reader sees. Backends are found through entry points instead."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Call):
            name = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", "")
            if name in STRING_IMPORTS:
                out.append(f"{node.lineno}: {ast.unparse(node)}")
        elif isinstance(node, ast.ImportFrom) and node.module == "importlib" and \
                any(a.name == "import_module" for a in node.names):
            out.append(f"{node.lineno}: from importlib import import_module")
    return out


def test_the_walker_finds_a_string_import():
    source = "import importlib\nimportlib.import_module('backends.sim')\nx = __import__('os')\nimport os\n"
    assert string_imports(source) == ["2: importlib.import_module('backends.sim')", "3: __import__('os')"]


@pytest.mark.parametrize("path", modules() + [pytest.param(p, id=p.relative_to(ROOT).as_posix())
                                              for p in sorted((ROOT / "benchmarks").rglob("*.py"))])
def test_no_module_imports_another_by_string(path):
    found = string_imports(path.read_text())
    assert not found, f"{path.relative_to(ROOT)}: import by string (write an ordinary import):\n" + "\n".join(found)


# -- the public methods of the base classes are never overridden ---------------------------------
def never_override() -> set[str]:
    """The methods docs/backends.md lists under "Never override", as the base classes define them."""
    text = (ROOT / "docs" / "backends.md").read_text()
    section = text.split("## Never override", 1)[1].split("\n## ", 1)[0]
    first_paragraph = section.split("\n\n")[1]  # after the heading's own line
    documented = set(re.findall(r"`(\w+)`", first_paragraph))
    defined = {name for cls in BASE_CLASSES for name in vars(cls)}
    return documented & defined


NEVER = never_override()


def overrides(cls: type) -> list[str]:
    """``Class.method`` for every never-override method a class outside robot_hal defines again."""
    bases = [b for b in cls.__mro__ if b.__module__.startswith("robot_hal.")]
    return [f"{c.__name__}.{name}" for c in cls.__mro__ if not c.__module__.startswith("robot_hal.")
            for name in vars(c) if name in NEVER and any(name in vars(b) for b in bases)]


def backend_classes() -> list:
    import importlib
    import importlib.util
    import inspect
    out = {}
    for path in sorted((ROOT / "backends").rglob("*.py")):
        rel = path.relative_to(ROOT).with_suffix("")
        name = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
        if rel.name == "__main__" or importlib.util.find_spec(name) is None:
            continue
        module = importlib.import_module(name)
        for cls in vars(module).values():
            if inspect.isclass(cls) and issubclass(cls, BASE_CLASSES) and cls.__module__ == name:
                out[f"{name}.{cls.__name__}"] = cls
    return [pytest.param(cls, id=key) for key, cls in sorted(out.items())]


def test_the_never_override_list_is_read():
    assert {"capture", "set_velocity", "command", "disable", "stop"} <= NEVER


def test_the_override_walker_finds_an_override():
    class Bad(devices.StereoHead):
        def capture(self):
            return None
    assert overrides(Bad) == ["Bad.capture"]


@pytest.mark.parametrize("cls", backend_classes())
def test_no_backend_overrides_a_public_method(cls):
    found = overrides(cls)
    assert not found, f"{', '.join(found)}: a public method of the base class redefined (override its hook)"


def test_every_room_of_the_learner_is_under_its_contract():
    """A new folder or module of devlearn/ is the learner's unless it is the app: the contract must
    name it, or it could import a backend unseen."""
    config = configparser.ConfigParser()
    config.read(ROOT / ".importlinter")
    sources = set(config["importlinter:contract:learner"]["source_modules"].split())
    rooms = {f"devlearn.{p.stem}" for p in (ROOT / "devlearn").iterdir()
             if (p.is_dir() and (p / "__init__.py").exists()) or (p.suffix == ".py" and not p.stem.startswith("__"))}
    assert rooms - {"devlearn.app"} == sources
