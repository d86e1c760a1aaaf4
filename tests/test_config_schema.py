"""One way to read and write a configuration table: ``pegtube.config_schema``."""

import dataclasses
import math
import tomllib

import pytest

from pegtube.config_schema import EMPTY_IS_NONE, flatten, from_mapping, to_mapping, to_toml, unflatten
from pegtube.errors import PegtubeError, check_number
from pegtube.robots import GuardLimits, Ros2Config, RsiConfig, RtdeConfig
from pegtube.sensors import FtSensorConfig


@dataclasses.dataclass(frozen=True)
class Inner:
    gain: float = 1.0

    def __post_init__(self):
        check_number("gain", self.gain, lo=0.0, lo_open=True)


@dataclasses.dataclass(frozen=True)
class Outer:
    name: str
    axis: tuple[float, float] = (0.0, 1.0)
    tag: str | None = dataclasses.field(default="T", metadata=EMPTY_IS_NONE)
    label: str | None = None
    inner: Inner = dataclasses.field(default_factory=Inner)


def test_a_table_becomes_the_dataclass_with_lists_as_tuples_and_sub_tables_nested():
    got = from_mapping(Outer, {"name": "a", "axis": [2.0, 3.0], "tag": "", "inner": {"gain": 2.0}}, "f: [o]")
    assert got == Outer("a", (2.0, 3.0), None, None, Inner(2.0))
    # "" is None only where declared so
    assert from_mapping(Outer, {"name": "a", "label": ""}, "f: [o]").label == ""


@pytest.mark.parametrize("table,message", [
    ({"name": "a", "nmae": 1}, "f: [o]: unknown keys ['nmae']; allowed: axis, inner, label, name, tag"),
    ({}, "f: [o]: name is required"),
    ({"name": "a", "inner": {"gain": -1.0}}, "f: [o.inner]: gain=-1.0 is out of range; allowed: a finite "
                                             "number > 0"),
    ({"name": "a", "inner": {"gian": 1.0}}, "f: [o.inner]: unknown keys ['gian']; allowed: gain"),
    ({"name": "a", "inner": 3}, "f: [o.inner] must be a table, got 3"),
    ({"name": "a", "old_gain": 2.0}, "f: [o]: old_gain has moved: set gain in [o.inner] (a note)"),
])
def test_every_mistake_is_one_line_naming_the_table_the_key_and_what_is_allowed(table, message):
    with pytest.raises(PegtubeError) as exc:
        from_mapping(Outer, table, "f: [o]", moved={"old_gain": ("inner", "gain", " (a note)")})
    assert str(exc.value) == message


def test_a_table_that_is_not_one():
    with pytest.raises(PegtubeError, match=r"^f: \[o\] must be a table, got \[1\]$"):
        from_mapping(Outer, [1], "f: [o]")


LINK_CONFIGS = [
    RsiConfig(), RtdeConfig(), Ros2Config(), FtSensorConfig(), GuardLimits(),
    RsiConfig(bind_host="10.0.0.2", controller_host="10.0.0.3", force_tag=None, stop_tag=None,
              limits=GuardLimits(max_step_mm=0.2, track_lag_s=0.1)),
    RtdeConfig(host="192.168.0.10", frequency_hz=500.0, vertical_rotvec=(math.pi, 0.0, 0.0),
               force_source="none"),
    Ros2Config(pose_topic="/a", wrench_topic="/b", target_topic="/c", vertical_quat_xyzw=(0.0, 1.0, 0.0, 0.0),
               limits=GuardLimits(workspace_mm=20.0)),
    FtSensorConfig(kind="onrobot", counts_per_force=1e4, counts_per_torque=1e5, filter_cutoff_hz=None,
                   mount_rotvec_deg=(0.0, 0.0, 90.0)),
]


@pytest.mark.parametrize("cfg", LINK_CONFIGS, ids=lambda c: type(c).__name__)
@pytest.mark.parametrize("changed_only", [False, True])
def test_every_config_written_as_toml_reads_back_equal(cfg, changed_only):
    text = to_toml({"t": to_mapping(cfg, changed_only=changed_only)})
    back = from_mapping(type(cfg), tomllib.loads(text).get("t", {}), "t")
    assert back == cfg, text


def test_the_toml_writer_keeps_every_value_exact():
    values = {"s": 'a "quoted" \\ back\nslash, ünïcode \x01', "pi": math.pi, "tiny": 1e-300, "big": 1e16,
              "neg": -0.0, "inf": math.inf, "ninf": -math.inf, "i": -7, "b": True, "f": False,
              "l": [1.5, 2, "x"], "key with space": 1, "inline": [{"a": 1}]}
    doc = {**values, "t": {"x": 1, "u": {"y": [0.1, 0.2]}}, "empty": {}}
    back = tomllib.loads(to_toml(doc))
    assert back == doc
    assert math.copysign(1.0, back["neg"]) == -1.0
    assert math.isnan(tomllib.loads(to_toml({"n": math.nan}))["n"])
    with pytest.raises(PegtubeError, match="not a TOML value"):
        to_toml({"o": object()})


@dataclasses.dataclass(frozen=True)
class NotNoneByDefault:
    x: float | None = 1.0


def test_a_none_that_toml_cannot_carry_is_an_error_not_a_lost_setting():
    assert to_mapping(Outer("a", tag=None)) == {"name": "a", "axis": [0.0, 1.0], "tag": "",
                                                "inner": {"gain": 1.0}}
    assert "label" not in to_mapping(Outer("a"))  # None is its default: left out
    with pytest.raises(PegtubeError, match="x=None cannot be written"):
        to_mapping(NotNoneByDefault(x=None))


def test_flatten_and_unflatten_are_inverse():
    nested = {"a": 1, "limits": {"max_step_mm": 0.5, "deep": {"x": [1, 2]}}, "b": "s"}
    flat = flatten(nested)
    assert flat == {"a": 1, "limits.max_step_mm": 0.5, "limits.deep.x": [1, 2], "b": "s"}
    assert unflatten(flat) == nested


def test_without_a_prefix_the_message_is_the_dataclass_own():
    with pytest.raises(PegtubeError, match=r"^unknown keys \['x'\]; allowed: gain$"):
        from_mapping(Inner, {"x": 1}, "")
    with pytest.raises(PegtubeError, match=r"^inner: gain=0 is out of range"):
        from_mapping(Outer, {"name": "a", "inner": {"gain": 0}}, "")
    # a prefix that is not a cell file's table: a dotted path (as control/config.py's has been)
    with pytest.raises(PegtubeError, match=r"^search\.inner: unknown keys \['g'\]"):
        from_mapping(Outer, {"name": "a", "inner": {"g": 0}}, "search")
    with pytest.raises(PegtubeError, match=r"^parameters: old_gain has moved: set inner\.gain$"):
        from_mapping(Outer, {"name": "a", "old_gain": 0}, "parameters",
                     moved={"old_gain": ("inner", "gain", "")})
    with pytest.raises(PegtubeError, match=r"^Inner must be a table"):
        from_mapping(Inner, 3, "")


def test_the_fast_preset_is_the_measured_setting_and_keys_override_it():
    """``preset = "fast"`` is exactly the setting of docs/cycle_time.md's 200-start run (its stored
    campaign spec) and of the fast fault campaign; ``paper`` is the defaults; other keys of the
    table override the preset; an unknown name is one line naming the allowed ones."""
    import tomllib
    from pathlib import Path

    import pytest

    from pegtube.campaign.store import read_spec
    from pegtube.control import InsertionConfig
    from pegtube.control.presets import PRESETS
    from pegtube.errors import PegtubeError

    docs = Path(__file__).parents[1] / "docs"
    fast = InsertionConfig.from_mapping({"preset": "fast"})
    measured = read_spec(docs / "cycle_time" / "cycle_lever_13" / "levers_13.csv").search
    assert fast == InsertionConfig.from_mapping(measured) and set(PRESETS["fast"]) == set(measured)
    faults = tomllib.loads((docs / "campaigns" / "faults_fast.toml").read_text())["campaign"]["search"]
    assert fast == InsertionConfig.from_mapping(faults)
    assert InsertionConfig.from_mapping({"preset": "paper"}) == InsertionConfig()
    turn3 = InsertionConfig.from_mapping({"preset": "fast", "rotation_time_s": 3.0})
    assert turn3.rotation_time_s == 3.0 and turn3.insert_speed_mm_s == fast.insert_speed_mm_s == 12.0
    with pytest.raises(PegtubeError, match=r"cell.toml: \[search\]: preset='quick' is unknown; "
                                           r"allowed: paper, fast"):
        InsertionConfig.from_mapping({"preset": "quick"}, "cell.toml: [search]")
