import dataclasses
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import pytest
import tomli_w

from robot_hal import ConfigError, RobotDescription, configfile
from robot_hal.configfile import bounds

SIM = Path(__file__).resolve().parents[2] / "config" / "sim.toml"


@dataclass(frozen=True)
class Inner:
    rate: float = field(default=1.0, metadata=bounds(gt=0))


@dataclass(frozen=True)
class Outer:
    name: str
    mode: Literal["a", "b"] = "a"
    count: int = 3
    sizes: tuple[int, ...] = (1, 2)
    inner: Inner = Inner()


def write(tmp_path: Path, text: str, name: str = "c.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_loads_nested_and_defaults(tmp_path):
    cfg = configfile.load(Outer, write(tmp_path, 'name = "x"\nsizes = [4, 5]\n[inner]\nrate = 2\n'))
    assert cfg == Outer("x", "a", 3, (4, 5), Inner(2.0))


@pytest.mark.parametrize("text, key, expected", [
    ('name = "x"\ncolour = 1\n', "colour", "unknown key"),
    ('name = 3\n', "name", "expected a string"),
    ('name = "x"\ncount = 1.5\n', "count", "expected an integer"),
    ('name = "x"\nmode = "c"\n', "mode", "expected one of 'a', 'b'"),
    ('name = "x"\n[inner]\nrate = -1\n', "inner.rate", "expected a value > 0"),
    ('count = 1\n', "name", "missing required key"),
    ('name = "x"\nsizes = [1, "two"]\n', "sizes[1]", "expected an integer"),
])
def test_bad_values_name_file_key_and_expectation(tmp_path, text, key, expected):
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        configfile.load(Outer, path)
    msg = str(err.value)
    assert msg.startswith(f"{path}: {key}: ") and expected in msg and "\n" not in msg


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
        configfile.load(Outer, tmp_path / "missing.toml")
    with pytest.raises(ConfigError, match="not valid TOML"):
        configfile.load(Outer, write(tmp_path, "name = \n"))


def standalone(path) -> str:
    """A robot TOML with its ``extends`` resolved, as one file whose keys a test can edit as text."""
    return tomli_w.dumps(configfile.read_robot_toml(path))


def test_robot_description_rules(tmp_path):
    desc = configfile.load(RobotDescription, SIM, "robot")
    assert tuple(desc.arm) == ("shoulder", "elbow", "wrist", "gripper")
    assert desc.arm["elbow"].name == "elbow"  # name filled from the table key
    text = re.sub(r"(\[robot\.arm\.elbow\]\nlower = )[-0-9.]+", r"\g<1>9.0", standalone(SIM))
    with pytest.raises(ConfigError, match=r"robot\.arm\.elbow: joint elbow: lower \(9\.0\) must be below upper"):
        configfile.load(RobotDescription, write(tmp_path, text), "robot")


def test_loaded_config_is_frozen():
    desc = configfile.load(RobotDescription, SIM, "robot")
    with pytest.raises(dataclasses.FrozenInstanceError):
        desc.name = "other"  # type: ignore[misc]
    with pytest.raises(TypeError):
        desc.arm["elbow"] = None  # type: ignore[index]


def test_to_plain_round_trips():
    desc = configfile.load(RobotDescription, SIM, "robot")
    assert configfile.build(RobotDescription, configfile.to_plain(desc)) == desc


@pytest.mark.parametrize("content, expected", [
    (b'name = "caf\xe9"\n', "not UTF-8 text (byte 0xe9 at offset 11)"),
    (b"name = " + b"[" * 3000 + b"]" * 3000 + b"\n", "nested too deeply"),
    (b"count = " + b"9" * 5000 + b"\n", "not valid TOML"),
])
def test_files_that_are_not_utf8_nest_too_deep_or_hold_giant_integers_are_one_line(tmp_path, content, expected):
    path = tmp_path / "c.toml"
    path.write_bytes(content)
    with pytest.raises(ConfigError) as err:
        configfile.load(Outer, path)
    assert str(err.value).startswith(str(path)) and expected in str(err.value) and "\n" not in str(err.value)


def test_read_json_checks_encoding_and_nesting(tmp_path):
    path = tmp_path / "x.json"
    path.write_bytes(b"[" * 100000 + b"]" * 100000)
    with pytest.raises(ConfigError, match="nested too deeply"):
        configfile.read_json(path)
    path.write_bytes(b'{"a": "\xff"}')
    with pytest.raises(ConfigError, match="not UTF-8"):
        configfile.read_json(path)
    with pytest.raises(ConfigError, match="is a folder"):
        configfile.read_json(tmp_path)
    path.write_text('{"a": {"b": 1, "b": 2}}')  # json.loads alone keeps the last b
    with pytest.raises(ConfigError, match="duplicate key 'b'"):
        configfile.read_json(path)


@pytest.mark.parametrize("text", ["count = 10000000000\n", "[inner]\nrate = 1e300\n",
                                  f"[inner]\nrate = {10 ** 400}\n", "[inner]\nrate = nan\n"])
def test_every_number_has_an_upper_bound(tmp_path, text):
    with pytest.raises(ConfigError, match=r"within \+-1e\+09"):
        configfile.load(Outer, write(tmp_path, 'name = "x"\n' + text))


@pytest.mark.parametrize("key, value, expected", [
    ("max_step", "1e300", "within +-1e+09"),
    ("max_velocity", "1e12", "within +-1e+09"),
    ("max_velocity", "500.0", "<= 100.0"),
    ("max_step", "0.0", "> 0"),
    ("lower", "-1000.0", ">= -100.0"),
])
def test_joint_limits_have_physical_ceilings(tmp_path, key, value, expected):
    text = re.sub(rf"(\[robot\.arm\.elbow\][^\[]*?\n{key} = )[-0-9.e]+", rf"\g<1>{value}", standalone(SIM))
    assert text != standalone(SIM)
    with pytest.raises(ConfigError) as err:
        configfile.load(RobotDescription, write(tmp_path, text), "robot")
    assert f"robot.arm.elbow.{key}" in str(err.value) and expected in str(err.value)


def test_a_robot_file_extends_one_description(tmp_path):
    """sim.toml and emulated.toml say only how they differ from config/body.toml; a chain of
    extends resolves from each file's own folder; a cycle or a bad reference is one error."""
    base = configfile.read_robot_toml(SIM.with_name("body.toml"))
    sim = configfile.read_robot_toml(SIM)
    assert "extends" not in sim and sim["robot"]["name"] == "devlearn-sim"
    assert sim["robot"]["arm"] == base["robot"]["arm"] and "sim" in sim
    emulated = configfile.read_robot_toml(SIM.with_name("emulated.toml"))
    assert emulated["robot"]["wheels"]["m1"]["max_velocity"] == 4.0 and emulated["robot"]["arm"] == base["robot"]["arm"]
    (tmp_path / "sub").mkdir()
    write(tmp_path / "sub", 'extends = "devlearn:sim.toml"\n[robot.camera]\nwidth = 96\n', "mine.toml")
    top = write(tmp_path, 'extends = "sub/mine.toml"\n[robot]\nname = "top"\n', "top.toml")
    data = configfile.read_robot_toml(top)
    assert data["robot"]["name"] == "top" and data["robot"]["camera"]["width"] == 96
    assert data["robot"]["camera"]["height"] == base["robot"]["camera"]["height"] and "sim" in data
    write(tmp_path, 'extends = "b.toml"\n', "a.toml")
    write(tmp_path, 'extends = "a.toml"\n', "b.toml")
    with pytest.raises(ConfigError, match="extends: a cycle"):
        configfile.read_robot_toml(tmp_path / "a.toml")
    with pytest.raises(ConfigError, match="extends: expected the path"):
        configfile.read_robot_toml(write(tmp_path, "extends = 3\n", "c.toml"))
    with pytest.raises(ConfigError, match="no such file"):
        configfile.read_robot_toml(write(tmp_path, 'extends = "missing.toml"\n', "d.toml"))
