"""The head package's structure: a new driver added by its own module and a registry line,
opened from a config file behind the safety layer; no import circle; no simulator import."""

from __future__ import annotations

import ast
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from app.heads import DRIVERS, ConfigError, SafeHead, load_config, open_head, register_driver
from tests.fake_head import FakeHead
from tracker.types import HeadCommand

ROOT = Path(__file__).resolve().parents[1]
HEADS = ROOT / "app" / "heads"


@pytest.fixture
def fake_driver():
    register_driver("fake", FakeHead)  # the one registry line of a new driver
    yield FakeHead
    DRIVERS.pop("fake")


def _fake_config(tmp_path: Path) -> Path:
    axis = {"id": "t", "min_deg": -30, "max_deg": 30, "max_speed_deg_s": 100}
    doc = {
        "protocol": "fake",
        "port": "fake://",
        "baud": 1,
        "watchdog_s": 1.0,
        "axes": {
            "tilt": {**axis, "max_accel_deg_s2": 1000},
            "verg_dom": {**axis, "id": "d", "max_accel_deg_s2": 1000},
            "verg_nondom": {**axis, "id": "n", "max_accel_deg_s2": 1000},
        },
    }
    path = tmp_path / "fake.json"
    path.write_text(json.dumps(doc))
    return path


def test_a_new_driver_opens_from_its_config_file_behind_the_safety_layer(fake_driver, tmp_path):
    path = _fake_config(tmp_path)
    assert load_config(path).protocol == "fake"
    head = open_head(path)  # what `otelo --head FILE.json` calls
    try:
        assert isinstance(head, SafeHead) and isinstance(head.head, fake_driver)
        head.command(HeadCommand("position", math.radians(50.0), 0.0, 0.0))
        assert head.flush()
        sent = [c for c in head.head.sent if c.kind == "position"]
        assert sent and sent[-1].tilt == pytest.approx(math.radians(30.0))  # cut to the limit
        assert head.read().tilt == pytest.approx(math.radians(30.0))
        assert head.status()["counters"]["clamped"] == 1
    finally:
        head.close()
    assert head.head.sent[-1].kind == "stop"  # stopped on close


def test_otelo_head_flag_opens_the_new_driver(fake_driver, tmp_path, monkeypatch):
    import app.server
    from app.cli import main

    opened = {}
    monkeypatch.setattr(app.server, "serve", lambda **kw: opened.update(kw) or 0)
    path = _fake_config(tmp_path)
    assert main(["--head", str(path), "--source", "video:l.avi,r.avi"]) == 0
    head = opened["head"]
    try:
        assert isinstance(head, SafeHead) and isinstance(head.head, fake_driver)
        head.command(HeadCommand("position", 0.0, math.radians(-80.0), 0.0))
        assert head.flush()
        assert head.read().verg_dom == pytest.approx(math.radians(-30.0))  # the soft limit
    finally:
        head.close()


def test_a_driver_rule_and_an_unknown_protocol_name_the_field(fake_driver, tmp_path):
    path = _fake_config(tmp_path)
    doc = json.loads(path.read_text())
    doc["axes"]["tilt"]["id"] = 7
    path.write_text(json.dumps(doc))
    with pytest.raises(ConfigError, match="fake.json: axes.tilt.id: must be a name"):
        load_config(path)
    doc["protocol"] = "can"
    path.write_text(json.dumps(doc))
    with pytest.raises(ConfigError, match="protocol: must be 'dynamixel', 'ptu' or 'fake'"):
        load_config(path)


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


MODULES = {_module_name(p): p for p in HEADS.rglob("*.py")}


def _imports(path: Path) -> set[str]:
    """Modules of app.heads a module imports, anywhere in it (TYPE_CHECKING blocks and
    function bodies included)."""
    package = "app.heads" + "".join(f".{p}" for p in path.parent.relative_to(HEADS).parts)
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                mod = f"{base}.{node.module}" if node.module else base
            else:
                mod = node.module or ""
            # `from pkg import name`: the module pkg.name if there is one, else pkg itself
            out |= {f"{mod}.{a.name}" if f"{mod}.{a.name}" in MODULES else mod for a in node.names}
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
    return {m for m in out if m.startswith("app.heads")}


def test_no_import_circle_in_app_heads():
    files = MODULES
    graph = {m: {i for i in _imports(p) if i in files and i != m} for m, p in files.items()}
    # A package's __init__ imports its modules; a module importing its own package is a circle.
    seen: dict[str, int] = {}

    def visit(m: str, stack: list[str]) -> None:
        seen[m] = 1
        for n in sorted(graph[m]):
            if seen.get(n) == 1:
                raise AssertionError("import circle: " + " -> ".join([*stack, m, n]))
            if n not in seen:
                visit(n, [*stack, m])
        seen[m] = 2

    for m in sorted(graph):
        if m not in seen:
            visit(m, [])
    assert "app.heads.registry" in graph["app.heads.config"]  # config dispatches on it
    assert not graph["app.heads.registry"]  # which imports no driver


def test_the_head_protocol_and_hardware_heads_do_not_import_the_simulator():
    tree = ast.parse((HEADS / "base.py").read_text())
    mods = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert not any(m and m.startswith("tracker.sim") for m in mods), mods
    code = "import sys, app.heads; print(any(m.startswith('tracker.sim') for m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.stdout.strip() == "False", out.stderr
