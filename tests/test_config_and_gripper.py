"""Stage configs (gpnet.config) and grippers as data (gpnet.gripper)."""

from __future__ import annotations

import dataclasses
import json

import pytest

from gpnet.config import StageConfig, require_positive
from gpnet.errors import ConfigError
from gpnet.gripper import available_grippers, load_gripper


@dataclasses.dataclass(frozen=True)
class _Demo(StageConfig):
    size: float = 1.0
    shape: tuple[int, int] = (2, 3)

    def validate(self) -> None:
        require_positive("demo", size=self.size)


def test_config_round_trips_and_validates():
    c = _Demo(size=2.5)
    assert _Demo.from_json(c.to_json()) == c
    with pytest.raises(ConfigError, match="size must be > 0"):
        _Demo(size=-1)
    with pytest.raises(ConfigError, match="unknown key"):
        _Demo.from_dict({"colour": 1})
    with pytest.raises(ConfigError, match="invalid JSON"):
        _Demo.from_json("{")


def test_default_gripper_matches_the_gpnet_box_gripper():
    g = load_gripper()
    assert "gpnet_box" in available_grippers()
    assert g.max_opening == pytest.approx(0.085)
    assert g.pad_size == (0.030, 0.022, 0.048)
    assert g.centre_offset == pytest.approx(0.015)
    assert g.urdf_path.is_file()


def test_gripper_folder_with_bad_values_is_rejected(tmp_path):
    spec = json.loads((load_gripper().urdf_path.parent / "gripper.json").read_text())
    spec["max_opening"] = -1
    (tmp_path / "gripper.json").write_text(json.dumps(spec))
    (tmp_path / "gripper.urdf").write_text("<robot/>")
    with pytest.raises(ConfigError, match="max_opening"):
        load_gripper(tmp_path)
    with pytest.raises(ConfigError, match="unknown gripper"):
        load_gripper("no_such_gripper")
    del spec["max_opening"]                      # the folder is the one source: no field has a default
    (tmp_path / "gripper.json").write_text(json.dumps(spec))
    with pytest.raises(ConfigError, match="max_opening"):
        load_gripper(tmp_path)


def test_constant_defaults_come_from_the_default_grippers_data():
    from gpnet.gripper import DEFAULT_MAX_OPENING, as_gripper, default_gripper
    from gpnet.model.network import GPNetConfig
    from gpnet.model.synthetic import FINGER_HALF_HEIGHT, MAX_OPENING
    from gpnet.sim.gpnet_protocol import GPNET_GRIPPER_OPENING, GpnetProtocolConfig

    g = default_gripper()
    assert DEFAULT_MAX_OPENING == g.max_opening == GPNetConfig().max_width == MAX_OPENING
    assert FINGER_HALF_HEIGHT == g.pad_half_height
    # the GPNet protocol's gripper is its own URDF's (the same 85 mm box gripper)
    assert GpnetProtocolConfig().max_opening == GPNET_GRIPPER_OPENING == g.max_opening
    assert as_gripper(None) is g and as_gripper(g) is g and as_gripper("robotiq_2f85_box").name == "robotiq_2f85_box"
    with pytest.raises(ConfigError, match="GripperSpec"):
        as_gripper(3)


@dataclasses.dataclass(frozen=True)
class _Outer(StageConfig):
    inner: _Demo = _Demo()
    name: str = "x"


def test_nested_configs_round_trip_and_hash():
    outer = _Outer(inner=_Demo(size=3.0, shape=(4, 5)))
    back = _Outer.from_json(outer.to_json())
    assert back == outer and isinstance(back.inner, _Demo) and back.inner.shape == (4, 5)
    assert back.sha256() == outer.sha256() != _Outer().sha256()
