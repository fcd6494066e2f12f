"""Hand-written YAML (config, scenarios) is read strictly: bounded size, no anchors or
aliases, no duplicate keys, and every error names the file, line and key."""

import time

import pytest

from rmdb_runtime.config import MAX_CONFIG_BYTES, load_config
from rmdb_runtime.errors import ConfigError
from rmdb_runtime.experiments.scenario import ScenarioError, load_scenario
from rmdb_runtime.yamlio import MAX_YAML_DEPTH, format_key_path, load_strict_yaml


def alias_bomb(levels: int = 9) -> str:
    """The billion-laughs class, in mappings (what the old key-line walk expanded): nine
    levels of nine aliases each, 702 bytes for 9**9 keys."""
    lines = ["a: &a {" + ", ".join(f"a{j}: 0" for j in range(9)) + "}"]
    for i in range(1, levels):
        prev, cur = chr(96 + i), chr(97 + i)
        lines.append(f"{cur}: &{cur} {{" + ", ".join(f"{cur}{j}: *{prev}" for j in range(9)) + "}")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("load, error", [(load_config, ConfigError), (load_scenario, ScenarioError)],
                         ids=["config", "scenario"])
def test_an_alias_bomb_is_refused_within_a_second(tmp_path, load, error):
    path = tmp_path / "bomb.yaml"
    path.write_text(alias_bomb())
    assert path.stat().st_size < 1024
    t0 = time.perf_counter()
    with pytest.raises(error, match=r"bomb.yaml:1: YAML anchors and aliases are not allowed"):
        load(path)
    assert time.perf_counter() - t0 < 1.0


def test_an_alias_further_down_names_its_line(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("executor:\n  rate_hz: 30\nrules:\n  locations: {a: [1, 2, 3]}\ngaze: *x\n")
    with pytest.raises(ConfigError, match=r"c.yaml:5: YAML anchors and aliases are not allowed \(alias \*x\)"):
        load_config(path)


def test_100_mb_config_is_refused_fast_naming_file_and_size(tmp_path):
    path = tmp_path / "huge.yaml"
    with open(path, "wb") as fh:  # sparse: 100 MB without writing them
        fh.write(b"executor:\n  rate_hz: 30\n")
        fh.truncate(100 * 1024 * 1024)
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match=rf"huge.yaml: config is 104857600 bytes, over the {MAX_CONFIG_BYTES}-byte limit"):
        load_config(path)
    assert time.perf_counter() - t0 < 0.5


def test_config_just_over_the_size_limit_is_refused(tmp_path):
    path = tmp_path / "big.yaml"
    path.write_text("# padding\n" * (MAX_CONFIG_BYTES // 10) + "clock: virtual\n")
    with pytest.raises(ConfigError, match=r"big.yaml: config is \d+ bytes, over the"):
        load_config(path)


@pytest.mark.parametrize("text, pattern", [
    ("executor:\n  rate_hz: 30\n  blend_frames: 10\n  rate_hz: 1\n",
     r"dup.yaml:4: key 'executor.rate_hz': duplicate key \(first at line 2\)"),
    ("executor:\n  rate_hz: 30\ngaze: {}\nexecutor:\n  rate_hz: 1\n",
     r"dup.yaml:4: key 'executor': duplicate key \(first at line 1\)"),
    ("rules:\n  locations: {desk: [1, 2, 3], desk: [0, 0, 0]}\n",
     r"dup.yaml:2: key 'rules.locations.desk': duplicate key"),
], ids=["key", "section", "flow-mapping-on-one-line"])
def test_duplicate_config_key_names_file_line_and_key_path(tmp_path, text, pattern):
    path = tmp_path / "dup.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=pattern):
        load_config(path)


@pytest.mark.parametrize("text, pattern", [
    ("name: x\nevents:\n  - {t: 0.5, arrive: amy, at: [0, 1, 1]}\n  - t: 1.0\n    say: hello\n    by: amy\n"
     "    say: goodbye\n", r"s.yaml:7: key 'events\[1\].say': duplicate key \(first at line 5\)"),
    ("events:\n  - {t: .nan, arrive: amy, at: [0, 1, 1]}\n", r"s.yaml:2: event 1: 't' must be a finite number"),
    ("events:\n  - {t: 0, arrive: amy, at: [0, .inf, 1]}\n",
     r"s.yaml:2: event 1: 'at': expected \[x, y, z\] in metres \(finite"),
], ids=["duplicate-key", "nan-time", "infinite-position"])
def test_a_bad_scenario_event_names_file_line_and_key(tmp_path, text, pattern):
    path = tmp_path / "s.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=pattern):
        load_scenario(path)


def test_nesting_deeper_than_the_bound_is_refused_not_a_recursion_error(tmp_path):
    path = tmp_path / "deep.yaml"
    path.write_text("a: " + "[" * 500 + "]" * 500 + "\n")
    with pytest.raises(ConfigError, match=rf"deep.yaml:1: nested deeper than {MAX_YAML_DEPTH} levels"):
        load_config(path)


def test_key_lines_cover_keys_and_sequence_items(tmp_path):
    path = tmp_path / "x.yaml"
    path.write_text("a:\n  b:\n    - 1\n    - {c: 2}\n")
    doc = load_strict_yaml(path, "test file", ValueError)
    assert doc.data == {"a": {"b": [1, {"c": 2}]}}
    assert doc.lines[("a", "b", 1, "c")] == 4 and doc.line(("a", "b", 0, "nope")) == 3
    assert format_key_path(("a", "b", 1, "c")) == "a.b[1].c"
