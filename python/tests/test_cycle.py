"""Cycle: embedded resources, files, arrays, validation, pickling."""

import pickle

import numpy as np
import pytest

import brakeblend as bb


def test_resources_match_the_cli_list():
    names = bb.Cycle.list_resources()
    assert names[0] == "wltc3b" and {"nedc", "us06", "ftp75"} <= set(names)
    for n in names:
        c = bb.Cycle.from_resource(n)
        assert c.name == n and len(c) == len(c.time_s) == len(c.speed_mps) >= 2
    c = bb.Cycle.from_resource("WLTC3B")
    assert c.duration_s == 1800.0 and abs(c.distance_m - 23266) < 1.0
    s = c.summary()
    assert s["name"] == "wltc3b" and s["max_speed_kmh"] > 130
    with pytest.raises(ValueError, match="nosuch"):
        bb.Cycle.from_resource("nosuch")


def test_arrays_round_trip_and_pickle():
    t = np.array([0.0, 5.0, 10.0, 18.0])
    v = np.array([0.0, 13.9, 13.9, 0.0])
    c = bb.Cycle.from_arrays(t, v, name="city")
    assert isinstance(c.time_s, np.ndarray) and c.time_s.dtype == np.float64
    assert np.array_equal(c.time_s, t) and np.array_equal(c.speed_mps, v)
    assert bb.Cycle.from_arrays(list(t), list(v), name="city") == c
    w = bb.Cycle.from_resource("wltc3b")
    for cyc in (c, w):
        back = pickle.loads(pickle.dumps(cyc))
        assert back == cyc and back.name == cyc.name
    assert bb.Cycle.from_arrays(w.time_s, w.speed_mps, name="wltc3b") == w


def test_a_cycle_going_back_in_time_is_a_value_error(tmp_path):
    with pytest.raises(ValueError, match="before the previous time"):
        bb.Cycle.from_arrays([0.0, 2.0, 1.0], [0.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="negative speed"):
        bb.Cycle.from_arrays([0.0, 1.0], [0.0, -1.0])
    with pytest.raises(ValueError, match="pair up"):
        bb.Cycle.from_arrays([0.0, 1.0, 2.0], [0.0, 1.0])
    f = tmp_path / "back.csv"
    f.write_text("time_s,speed_kmh\n0,0\n2,5\n1,5\n")
    with pytest.raises(ValueError, match="line 4"):
        bb.Cycle.from_file(f)
    with pytest.raises(FileNotFoundError):
        bb.Cycle.from_file(tmp_path / "none.csv")
    with pytest.raises(TypeError):
        bb.Cycle.from_arrays("0,1", [0, 1])


def test_a_csv_file_is_read_as_the_cli_reads_it(tmp_path):
    f = tmp_path / "short.csv"
    f.write_text("time_s,speed_kmh\n0,0\n10,36\n20,0\n")
    c = bb.Cycle.from_file(f)
    assert c.name == "short"
    assert np.allclose(c.speed_mps, [0.0, 10.0, 0.0])
