"""The TOML loop configuration of relayid batch: parsing, defaults, matching, every error."""

from __future__ import annotations

from pathlib import Path

import pytest

from relayid.config import default_config, glob_regex, load_config, parse_config
from relayid.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]

GOOD = """\
[defaults]
timezone = "Europe/Amsterdam"
sample_time = 0.1

[[loop]]
name = "TIC101"
match = ["*.csv", "hist/**/*.parquet"]
u = "TIC101.OP"
y = "TIC101.PV"
sp = "TIC101.SP"
u0 = 50
settle_tolerance = 0.01

[[loop]]
name = "TIC101"
match = "*.mcap"
u = "/tic101/op"
y = "/tic101/pv"
time_source = "header"
format = "mcap"

[[loop]]
name = "FIC200"
match = "plant_*.csv"
min_settled_periods = 3
"""


def test_config_reads_loops_with_defaults(tmp_path):
    p = tmp_path / "loops.toml"
    p.write_text(GOOD)
    cfg = load_config(p)
    assert [s.name for s in cfg.loops] == ["TIC101", "TIC101", "FIC200"]
    assert [s.line for s in cfg.loops] == [5, 14, 22]
    a = cfg.loops[0]
    assert a.match == ("*.csv", "hist/**/*.parquet")
    assert a.settings["read"] == {"timezone": "Europe/Amsterdam", "sample_time": 0.1}
    assert a.settings["analysis"] == {"u0": 50, "settle_tolerance": 0.01}
    kw = a.analyze_kwargs()
    assert kw["u"] == "TIC101.OP" and kw["sp"] == "TIC101.SP" and kw["format"] is None
    assert kw["options"].u0 == 50 and kw["read_options"].timezone == "Europe/Amsterdam"
    assert cfg.loops[1].analyze_kwargs()["read_options"].time_source == "header"
    assert cfg.sha256 and cfg.path == str(p)


def test_loops_for_takes_every_loop_once_first_table_of_a_name():
    cfg = parse_config(GOOD)
    assert [(s.name, s.index) for s in cfg.loops_for("plant_1.csv")] == [
        ("TIC101", 0),
        ("FIC200", 2),
    ]
    assert [s.index for s in cfg.loops_for("ros/x.mcap")] == [1]
    assert [s.index for s in cfg.loops_for("hist/2026/03/x.parquet")] == [0]
    assert cfg.loops_for("x.parquet") == []  # only under hist/
    assert cfg.loops_for("notes.txt") == []


def test_config_hash_follows_settings_not_match():
    a = parse_config('[[loop]]\nname = "L"\nmatch = "*.csv"\nu0 = 1.0\n').loops[0]
    b = parse_config('[[loop]]\nname = "L"\nmatch = "*.parquet"\nu0 = 1.0\n').loops[0]
    c = parse_config('[[loop]]\nname = "L"\nmatch = "*.csv"\nu0 = 2.0\n').loops[0]
    d = parse_config('[defaults]\nu0 = 1.0\n[[loop]]\nname = "L"\nmatch = "*.csv"\n').loops[0]
    assert a.config_hash == b.config_hash == d.config_hash != c.config_hash


def test_default_config_is_one_loop_over_everything():
    (spec,) = default_config().loops
    assert spec.name == "default" and spec.matches("any/depth/x.bag")
    assert spec.analyze_kwargs()["u"] is None


@pytest.mark.parametrize(
    ("pattern", "path", "hit"),
    [
        ("*.csv", "a.csv", True),
        ("*.csv", "sub/deeper/a.csv", True),  # no slash: the file name at any depth
        ("sub/*.csv", "sub/a.csv", True),
        ("sub/*.csv", "sub/deeper/a.csv", False),
        ("sub/**/*.csv", "sub/a.csv", True),
        ("sub/**/*.csv", "sub/x/y/a.csv", True),
        ("**", "x/y.bag", True),
        ("r?.bag", "r1.bag", True),
        ("r?.bag", "r10.bag", False),
        ("[ab].csv", "b.csv", True),
        ("[!ab].csv", "b.csv", False),
        ("*.csv", "a.csv.bak", False),
        ("a+b(1).csv", "a+b(1).csv", True),  # regex characters are literal
    ],
)
def test_glob_patterns(pattern, path, hit):
    spec = parse_config(f'[[loop]]\nname = "L"\nmatch = {pattern!r}\n'.replace("'", '"')).loops[0]
    assert spec.matches(path) is hit


def test_glob_regex_rejects_unterminated_class():
    import re

    with pytest.raises(re.error, match="unterminated"):
        glob_regex("[abc")


BAD = [
    # (text, expected line, message regex)
    ('[[loop]]\nname = "L"\nu = \n', 3, r"invalid TOML: .*line 3"),
    ('[[loop]]\nname = "L"\nname = "M"\n', 3, r"invalid TOML: .*line 3"),
    ("", None, r"no \[\[loop\]\] table"),
    ('loop = "x"\n', 1, r"'loop' must be an array of tables"),
    ('title = "x"\n[[loop]]\nname = "L"\n', 1, r"unknown key 'title' \(known: loop, defaults\)"),
    ('[[loop]]\nmatch = "*.csv"\n', 1, r"\[\[loop\]\] #1 has no 'name'"),
    ('[[loop]]\nname = ""\n', 2, r"'name' must be a non-empty string"),
    ("[[loop]]\nname = 5\n", 2, r"'name' must be a non-empty string"),
    (
        '[[loop]]\nname = "A"\n\n[[loop]]\nname = "B"\nsmaple_time = 1\n',
        6,
        r"\[\[loop\]\] #2 'B': unknown key 'smaple_time' \(did you mean 'sample_time'\?\)",
    ),
    ('[[loop]]\nname = "A"\nbogus = 1\n', 3, r"unknown key 'bogus' \(known: name, match, u,"),
    ('[[loop]]\nname = "A"\nsample_time = "fast"\n', 3, r"'sample_time' must be a number"),
    ('[[loop]]\nname = "A"\nsample_time = -1\n', 3, r"'sample_time' must be positive"),
    ('[[loop]]\nname = "A"\nu0 = true\n', 3, r"'u0' must be a number, not a boolean"),
    ('[[loop]]\nname = "A"\nu0 = nan\n', 3, r"'u0' must be finite"),
    ('[[loop]]\nname = "A"\nmin_settled_periods = 2.5\n', 3, r"must be an integer, not a number"),
    ('[[loop]]\nname = "A"\nmin_settled_periods = 0\n', 3, r"must be at least 1"),
    ('[[loop]]\nname = "A"\nu = 3\n', 3, r"'u' must be a non-empty string"),
    ('[[loop]]\nname = "A"\nformat = "xlsx"\n', 3, r"'format' must be one of ros2bag, mcap"),
    ('[[loop]]\nname = "A"\ntime_source = "wall"\n', 3, r"must be one of log, header"),
    ('[[loop]]\nname = "A"\ntimezone = "Mars/Olympus"\n', 3, r"not an IANA time zone"),
    ('[[loop]]\nname = "A"\nmatch = []\n', 3, r"a glob or a non-empty list of globs"),
    ('[[loop]]\nname = "A"\nmatch = ["*.csv", 3]\n', 3, r"a glob or a non-empty list"),
    ('[[loop]]\nname = "A"\nmatch = "/etc/*.csv"\n', 3, r"must be relative to the input folder"),
    ('[[loop]]\nname = "A"\nmatch = "../*.csv"\n', 3, r"must be relative to the input folder"),
    ('[[loop]]\nname = "A"\nmatch = "[ab"\n', 3, r"is not a valid glob"),
    ('defaults = 3\n[[loop]]\nname = "A"\n', 1, r"'defaults' must be a table"),
    ('[defaults]\nname = "X"\n[[loop]]\nname = "A"\n', 2, r"\[defaults\] cannot set 'name'"),
    ('[defaults]\ngap_factor = 0\n[[loop]]\nname = "A"\n', 2, r"\[defaults\]: 'gap_factor'"),
    ('[[loop]]\nname = "A"\n"y0" = "x"\n', 3, r"'y0' must be a number"),
    ('[[loop]]\nname = "A"\nu_min = 100\nu_max = 0\n', 1, r"u_min \(100\) must be below"),
]


@pytest.mark.parametrize(("text", "line", "msg"), BAD)
def test_invalid_config_names_file_and_line(tmp_path, text, line, msg):
    p = tmp_path / "loops.toml"
    p.write_text(text)
    where = f"{p}, line {line}: " if line and "invalid TOML" not in msg else f"{p}: "
    with pytest.raises(ConfigError, match=msg) as info:
        load_config(p)
    assert str(info.value).startswith(where)
    assert "\n" not in str(info.value)


def test_unreadable_config_files(tmp_path):
    with pytest.raises(ConfigError, match=r"missing.toml: cannot read the config"):
        load_config(tmp_path / "missing.toml")
    p = tmp_path / "latin1.toml"
    p.write_bytes(b'[[loop]]\nname = "caf\xe9"\n')
    with pytest.raises(ConfigError, match="latin1.toml: the config is not UTF-8 text"):
        load_config(p)


def test_sample_logs_config_is_valid():
    cfg = load_config(REPO / "sample_logs" / "loops.toml")
    assert {s.name for s in cfg.loops} == {"ex1_wood_berry", "ex3_fopdt", "ex4_sopdt"}
    assert cfg.loops_for("ex4_sopdt_50ms.ros2")[0].settings["u"] == "/tic101/op"
    assert cfg.loops_for("ex4_sopdt_50ms.ros2")[0].settings["sp"] == "/tic101/sp"
    assert cfg.loops_for("ex1_wood_berry.csv")[0].settings["sp"] == "TIC101.SP"  # [defaults]
    assert cfg.loops_for("ex3_fopdt.csv")[0].settings["u"] == "TIC101.OP"
    assert cfg.loops_for("ex4_sopdt_50ms.json.mcap")[0].settings["y"] == "/tic101/pv"
