"""Tests of steerfeel.io: file round trips, validation messages, sampling policy."""

import os
import tempfile
import warnings

import numpy as np
import pytest
import scipy.io
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from steerfeel.errors import DataError, ParameterError
from steerfeel.io import (
    MAX_MAGNITUDE,
    SamplingInfo,
    SamplingWarning,
    TrialData,
    check_sampling,
    read_trial_data,
    resample_uniform,
    write_trial_data,
)
from steerfeel.signals import SIGNAL_UNITS

WINDOWS = {"discard": [0.0, 6.0], "identification": [6.0, 24.0], "validation": [24.0, 30.0]}


def make_trial(n=301, dt=0.1, **meta):
    """A small record 0 .. 30 s at 10 Hz with awkward floats."""
    rng = np.random.default_rng(7)
    time = np.arange(n) * dt
    metadata = {
        "trial": 2,
        "driver": "D07",
        "dt": dt,
        "seed": 12345,
        "noise": True,
        "source": "simulation",
        "windows": WINDOWS,
        "duration": n * dt,
    }
    metadata.update(meta)
    return TrialData.from_arrays(
        time,
        metadata=metadata,
        r=np.sin(time) / 3.0,
        T_d=rng.standard_normal(n) * 1e-7,
        theta_sw=rng.standard_normal(n) * np.pi,
        F_y=np.full(n, 5e-324),  # a subnormal survives the text round trip
    )


def write_csv(path, columns, rows, meta_lines=()):
    lines = list(meta_lines) + [",".join(columns)] + [",".join(map(str, r)) for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def good_rows(n=20, dt=0.1):
    return [[repr(k * dt), "0.0", "0.5", repr(0.01 * k)] for k in range(n)]


COLS = ["time", "r", "T_d", "theta_sw"]


def expect_error(path, *fragments, exc=DataError, **kwargs):
    with pytest.raises(exc) as info:
        read_trial_data(path, **kwargs)
    msg = str(info.value)
    assert "\n" not in msg
    for fragment in fragments:
        assert fragment in msg, msg
    return msg


# ----------------------------------------------------------------------------
# round trips
# ----------------------------------------------------------------------------


def assert_same_record(a, b):
    np.testing.assert_array_equal(a.time, b.time)
    assert a.names == b.names
    for name in a.names:
        np.testing.assert_array_equal(a[name], b[name])
        # bit-exact, including the sign of zero and subnormals
        assert a[name].tobytes() == b[name].tobytes()
    for key in ("trial", "driver", "dt", "seed", "units", "windows", "noise", "source", "duration"):
        assert a.metadata[key] == b.metadata[key], key


@pytest.mark.parametrize("ext", [".csv", ".mat"])
def test_round_trip_is_exact(tmp_path, ext):
    data = make_trial()
    path = tmp_path / f"trial_02{ext}"
    write_trial_data(data, path)
    back = read_trial_data(path)
    assert_same_record(data, back)
    assert back.metadata["dt"] == 0.1
    assert back.metadata["units"]["theta_sw"] == "rad"
    assert back.metadata["units"]["T_d"] == "N m"
    assert back.metadata["units"]["time"] == "s"
    assert back.metadata["sampling"]["action"] == "mean"
    assert back.metadata["file"] == str(path)
    # written twice and read again: still identical
    path2 = tmp_path / f"again{ext}"
    write_trial_data(back, path2)
    assert_same_record(data, read_trial_data(path2))


def test_csv_layout(tmp_path):
    data = make_trial(n=5, dt=0.5, windows=None, duration=None)
    path = tmp_path / "t.csv"
    data.to_csv(path)
    lines = path.read_text().splitlines()
    assert lines[0] == "# trial: 2"
    assert '# driver: "D07"' in lines
    assert "# dt: 0.5" in lines
    units_line = [ln for ln in lines if ln.startswith("# units: ")][0]
    assert '"theta_sw": "rad"' in units_line
    header = lines.index("time,r,T_d,theta_sw,F_y")
    assert all(ln.startswith("# ") for ln in lines[:header])
    assert lines[header + 2].split(",")[0] == "0.5"
    assert len(lines) == header + 1 + 5


def test_mat_layout(tmp_path):
    data = make_trial(n=11, dt=0.5, windows=None, duration=None)
    path = tmp_path / "t.mat"
    data.to_mat(path)
    raw = scipy.io.loadmat(path)
    assert raw["time"].shape == (11, 1)
    assert raw["theta_sw"].shape == (11, 1)
    np.testing.assert_array_equal(raw["theta_sw"][:, 0], data.theta_sw)
    import json

    meta = json.loads(str(raw["metadata"][0]))
    assert meta["driver"] == "D07"
    assert meta["units"]["r"] == "m"


@settings(max_examples=25, deadline=None)
@given(
    arrays(
        np.float64,
        st.integers(2, 8),
        elements=st.floats(allow_nan=False, allow_infinity=False, min_value=-MAX_MAGNITUDE, max_value=MAX_MAGNITUDE),
    )
)
def test_csv_round_trip_any_finite_floats(values):
    """Bit-exact round trip of every value the reader accepts (|x| <= MAX_MAGNITUDE; beyond it a file is
    refused as corrupt, test_values_beyond_the_magnitude_limit_are_refused)."""
    n = values.size
    data = TrialData.from_arrays(np.arange(n) * 0.25, r=values, T_d=-values, theta_sw=values[::-1])
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "h.csv")
        data.to_csv(path)
        back = read_trial_data(path)
    for name in ("r", "T_d", "theta_sw"):
        assert back[name].tobytes() == data[name].tobytes()


def test_values_beyond_the_magnitude_limit_are_refused(tmp_path):
    """Issue 12: a record holding 1e308 was read, and plotting it crashed."""
    data = TrialData.from_arrays(np.arange(4) * 0.25, r=[0.0, 1e308, 0.0, 0.0], T_d=np.zeros(4), theta_sw=np.zeros(4))
    data.to_csv(tmp_path / "big.csv")
    with pytest.raises(DataError, match=r"big.csv: column 'r', row 2: value 1e\+308 exceeds 1e\+12"):
        read_trial_data(tmp_path / "big.csv")


# ----------------------------------------------------------------------------
# TrialData object
# ----------------------------------------------------------------------------


def test_access_and_window():
    data = make_trial()
    assert data.names == ["r", "T_d", "theta_sw", "F_y"]
    assert data.n_samples == 301
    assert data.dt == 0.1
    assert data.theta_sw is data["theta_sw"] is data.signals["theta_sw"]
    assert data["time"] is data.time
    with pytest.raises(AttributeError):
        data.no_such_signal
    with pytest.raises(KeyError):
        data["no_such_signal"]
    assert data.metadata["units"] == {n: SIGNAL_UNITS[n] for n in ["time", *data.names]}

    ident = data.window("identification")
    assert ident.n_samples == 180  # 6.0 <= t < 24.0 at 10 Hz
    assert ident.time[0] == pytest.approx(6.0)
    assert ident.time[-1] == pytest.approx(23.9)
    np.testing.assert_array_equal(ident.theta_sw, data.theta_sw[60:240])
    assert "windows" not in ident.metadata
    assert ident.metadata["window"] == {"name": "identification", "start": 6.0, "end": 24.0}
    assert ident.metadata["duration"] == 18.0
    assert data.window("discard").n_samples == 60
    assert data.window("validation").n_samples == 60  # 24.0 <= t < 30.0; t = 30.0 excluded
    with pytest.raises(ParameterError, match="unknown window 'fit'"):
        data.window("fit")


def test_window_round_trip(tmp_path):
    ident = make_trial().window("identification")
    path = tmp_path / "ident.csv"
    ident.to_csv(path)
    back = read_trial_data(path)
    np.testing.assert_array_equal(back.theta_sw, ident.theta_sw)


def test_copy_is_deep():
    data = make_trial()
    dup = data.copy()
    dup.theta_sw[0] = 99.0
    dup.metadata["windows"]["discard"][1] = 1.0
    assert data.theta_sw[0] != 99.0
    assert data.metadata["windows"]["discard"] == [0.0, 6.0]


def test_from_arrays_validates():
    t = np.arange(5.0)
    with pytest.raises(DataError, match="column 'r' has shape"):
        TrialData.from_arrays(t, r=np.zeros(4), T_d=np.zeros(5), theta_sw=np.zeros(5))
    with pytest.raises(DataError, match="missing required column 'T_d'"):
        TrialData.from_arrays(t, r=np.zeros(5), theta_sw=np.zeros(5))
    with pytest.raises(DataError, match="'theta_sw' is in 'deg'"):
        TrialData.from_arrays(t, metadata={"units": {"theta_sw": "deg"}}, r=t, T_d=t, theta_sw=t)
    data = TrialData.from_arrays(t * 0.02, r=t, T_d=t, theta_sw=t)
    assert data.dt == pytest.approx(0.02)
    assert data.metadata["trial"] is None and data.metadata["driver"] is None


# ----------------------------------------------------------------------------
# bad inputs: one-line DataError naming file, column and row
# ----------------------------------------------------------------------------


def test_missing_column(tmp_path):
    rows = [[r[0], r[1], r[3]] for r in good_rows()]
    path = write_csv(tmp_path / "trial_02.csv", ["time", "r", "theta_sw"], rows)
    msg = expect_error(path, "trial_02.csv", "missing required column 'T_d'")
    assert "(columns found: time, r, theta_sw)" in msg


def test_missing_column_mat(tmp_path):
    path = tmp_path / "trial_03.mat"
    scipy.io.savemat(path, {"time": np.arange(5.0), "r": np.zeros(5), "T_d": np.zeros(5)})
    expect_error(path, "trial_03.mat", "missing required column 'theta_sw'")


@pytest.mark.parametrize("token, shown", [("nan", "NaN"), ("inf", "inf"), ("-inf", "-inf")])
def test_nonfinite_value(tmp_path, token, shown):
    rows = good_rows()
    rows[16][3] = token  # data row 17
    rows[18][1] = "nan"  # a later one must not be reported
    path = write_csv(tmp_path / "trial_02.csv", COLS, rows)
    msg = expect_error(path, "trial_02.csv", "column 'theta_sw'", "row 17", f"value is {shown}")
    assert msg == f"{path}: column 'theta_sw', row 17: value is {shown}"


def test_nan_in_mat(tmp_path):
    theta = np.zeros(20)
    theta[4] = np.nan
    path = tmp_path / "trial_04.mat"
    t = np.arange(20) * 0.1
    scipy.io.savemat(path, {"time": t, "r": t, "T_d": t, "theta_sw": theta})
    expect_error(path, "trial_04.mat", "column 'theta_sw'", "row 5", "NaN")


def test_time_not_increasing(tmp_path):
    rows = good_rows()
    rows[9][0] = rows[8][0]  # row 10 repeats the time of row 9
    path = write_csv(tmp_path / "trial_02.csv", COLS, rows)
    expect_error(path, "trial_02.csv", "column 'time'", "row 10", "not strictly increasing")


def test_non_numeric_cell(tmp_path):
    rows = good_rows()
    rows[4][2] = "abc"
    path = write_csv(tmp_path / "trial_02.csv", COLS, rows)
    expect_error(path, "trial_02.csv", "column 'T_d'", "row 5", "'abc' is not a number")


def test_empty_cell(tmp_path):
    rows = good_rows()
    rows[6][1] = ""
    path = write_csv(tmp_path / "trial_02.csv", COLS, rows)
    expect_error(path, "trial_02.csv", "column 'r'", "row 7", "empty")


def test_ragged_row(tmp_path):
    rows = good_rows()
    rows[11] = rows[11][:3]
    path = write_csv(tmp_path / "trial_02.csv", COLS, rows)
    expect_error(path, "trial_02.csv", "row 12", "3 values but 4 columns")


def test_ragged_mat(tmp_path):
    path = tmp_path / "trial_05.mat"
    t = np.arange(20) * 0.1
    scipy.io.savemat(path, {"time": t, "r": t, "T_d": t[:-1], "theta_sw": t})
    expect_error(path, "trial_05.mat", "column 'T_d' has 19 samples but 'time' has 20")


def test_too_short_record(tmp_path):
    meta = ['# windows: {"identification": [0, 1], "validation": [1, 5]}']
    path = write_csv(tmp_path / "trial_02.csv", COLS, good_rows(20), meta)  # 2 s
    expect_error(path, "trial_02.csv", "record too short", "5 s needed", "found 2 s")
    path = write_csv(tmp_path / "trial_06.csv", COLS, good_rows(20), ["# duration: 3.0"])
    expect_error(path, "trial_06.csv", "3 s needed", "found 2 s")
    # min_duration overrides the metadata
    path = write_csv(tmp_path / "trial_07.csv", COLS, good_rows(20))
    expect_error(path, "trial_07.csv", "record too short", "2.5 s needed", min_duration=2.5)
    assert read_trial_data(path, min_duration=2.0).n_samples == 20


def test_fewer_than_two_samples(tmp_path):
    path = write_csv(tmp_path / "trial_02.csv", COLS, good_rows(1))
    expect_error(path, "trial_02.csv", "fewer than 2 samples (found 1)")


def test_unknown_extension(tmp_path):
    path = tmp_path / "trial_02.txt"
    path.write_text("time,r,T_d,theta_sw\n")
    expect_error(path, "trial_02.txt", "unknown file type '.txt'")
    with pytest.raises(DataError, match="trial_02.txt"):
        write_trial_data(make_trial(), path)


def test_missing_file(tmp_path):
    expect_error(tmp_path / "nope.csv", "nope.csv", "file not found")
    expect_error(tmp_path / "nope.mat", "nope.mat", "file not found")


def test_empty_file(tmp_path):
    path = tmp_path / "empty.csv"
    path.write_text("")
    expect_error(path, "empty.csv", "file is empty")
    path = tmp_path / "blank.csv"
    path.write_text("\n\n  \n")
    expect_error(path, "blank.csv", "file is empty")
    path = tmp_path / "empty.mat"
    path.write_bytes(b"")
    expect_error(path, "empty.mat", "file is empty")


def test_not_a_mat_file(tmp_path):
    path = tmp_path / "junk.mat"
    path.write_bytes(b"this is not a MAT file at all" * 10)
    expect_error(path, "junk.mat", "not a readable MAT file")


def test_malformed_metadata(tmp_path):
    path = write_csv(tmp_path / "m1.csv", COLS, good_rows(), ["# trial: 2", "# driver D01"])
    expect_error(path, "m1.csv", "line 2", "malformed metadata line")
    path = write_csv(tmp_path / "m2.csv", COLS, good_rows(), ["# driver: D01"])
    expect_error(path, "m2.csv", "line 1", "metadata 'driver'", "not valid JSON")
    path = write_csv(tmp_path / "m3.csv", COLS, good_rows(), ["# trial: 2", "# trial: 3"])
    expect_error(path, "m3.csv", "line 2", "duplicate metadata key 'trial'")
    path = write_csv(tmp_path / "m4.csv", COLS, good_rows(), ['# trial: "two"'])
    expect_error(path, "m4.csv", "metadata 'trial'", "integer")
    path = write_csv(tmp_path / "m5.csv", COLS, good_rows(), ['# units: {"theta_sw": "deg"}'])
    expect_error(path, "m5.csv", "'theta_sw' is in 'deg'")


def test_malformed_header_row(tmp_path):
    path = write_csv(tmp_path / "h1.csv", ["time", "r", "", "theta_sw"], good_rows())
    expect_error(path, "h1.csv", "column header row", "position 3")
    path = write_csv(tmp_path / "h2.csv", ["time", "r", "r", "theta_sw"], good_rows())
    expect_error(path, "h2.csv", "duplicate column 'r'")
    path = tmp_path / "h3.csv"
    path.write_text("0.0,0.0,0.5,0.0\n0.1,0.0,0.5,0.001\n")
    expect_error(path, "h3.csv", "column header row", "'0.0' is not a column name")


def test_require_ids(tmp_path):
    path = write_csv(tmp_path / "trial_02.csv", COLS, good_rows(), ["# trial: 2"])
    expect_error(path, "trial_02.csv", "'driver'", "cohort manifest", require_ids=True)
    assert read_trial_data(path).metadata["driver"] is None  # fine without require_ids
    path = write_csv(tmp_path / "ok.csv", COLS, good_rows(), ["# trial: 2", '# driver: "D01"'])
    data = read_trial_data(path, require_ids=True)
    assert (data.metadata["trial"], data.metadata["driver"]) == (2, "D01")


def test_bad_sampling_option(tmp_path):
    path = write_csv(tmp_path / "trial_02.csv", COLS, good_rows())
    msg = expect_error(path, "--sampling", "'linear'", "mean", "resample", exc=ParameterError, sampling="linear")
    assert "\n" not in msg
    with pytest.raises(ParameterError, match="--sampling"):
        check_sampling(np.arange(5.0), sampling="nearest")


# ----------------------------------------------------------------------------
# sampling policy
# ----------------------------------------------------------------------------


def jittered_time(n, dt, jitter):
    """Time steps alternating dt(1 - jitter), dt(1 + jitter): std/mean == jitter exactly.

    ``n`` odd so that the steps pair up and the mean step is ``dt``.
    """
    k = np.arange(n)
    return k * dt + jitter * dt * ((-1.0) ** k - 1.0) / 2.0


def test_jitter_formula():
    t = jittered_time(101, 0.01, 0.05)
    d = np.diff(t)
    assert np.std(d) / np.mean(d) == pytest.approx(0.05, rel=1e-9)


def test_small_jitter_uses_mean(tmp_path):
    t = jittered_time(201, 0.01, 0.005)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        info = check_sampling(t, source="x.csv")
    assert info == SamplingInfo(
        dt=pytest.approx(0.01), jitter=pytest.approx(0.005), action="mean", n_samples=201, forced=False
    )
    # the file reader keeps the time stamps
    path = tmp_path / "j05.csv"
    TrialData.from_arrays(t, r=t, T_d=t, theta_sw=2 * t).to_csv(path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        data = read_trial_data(path)
    np.testing.assert_array_equal(data.time, t)
    assert data.metadata["sampling"]["action"] == "mean"
    assert data.metadata["sampling"]["jitter"] == pytest.approx(0.005)
    assert data.dt == pytest.approx(0.01, rel=1e-12)


def test_medium_jitter_resamples(tmp_path):
    t = jittered_time(201, 0.01, 0.05)
    with pytest.warns(SamplingWarning, match=r"x\.csv.*5 %"):
        info = check_sampling(t, source="x.csv")
    assert info.action == "resample"
    assert info.jitter == pytest.approx(0.05)
    assert info.n_samples == 201

    path = tmp_path / "j5.csv"
    TrialData.from_arrays(t, r=2.0 + 3.0 * t, T_d=-t, theta_sw=0.5 * t).to_csv(path)
    with pytest.warns(SamplingWarning, match=r"j5\.csv.*jitter 5 %"):
        data = read_trial_data(path)
    grid = np.arange(201) * data.dt
    assert data.dt == pytest.approx(0.01, rel=1e-12)
    np.testing.assert_allclose(data.time, grid, rtol=0, atol=1e-15)
    np.testing.assert_allclose(data.r, 2.0 + 3.0 * grid, rtol=1e-13, atol=0)
    np.testing.assert_allclose(data.theta_sw, 0.5 * grid, rtol=1e-13, atol=1e-16)
    assert data.metadata["sampling"]["action"] == "resample"
    assert data.metadata["sampling"]["jitter"] == pytest.approx(0.05)
    # uniform now: reading the written result again needs no resampling
    path2 = tmp_path / "j5_uniform.csv"
    data.to_csv(path2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert read_trial_data(path2).metadata["sampling"]["action"] == "mean"


def test_large_jitter_refused(tmp_path):
    t = jittered_time(201, 0.01, 0.20)
    with pytest.raises(DataError, match=r"x\.csv.*jitter 20 %"):
        check_sampling(t, source="x.csv")
    path = tmp_path / "j20.csv"
    TrialData.from_arrays(t, r=t, T_d=t, theta_sw=t).to_csv(path)
    expect_error(path, "j20.csv", "jitter 20 %", "10 %", "--sampling")


def test_forced_modes(tmp_path):
    t = jittered_time(201, 0.01, 0.20)
    with pytest.warns(SamplingWarning, match="20 %"):
        info = check_sampling(t, sampling="mean")
    assert (info.action, info.forced, info.n_samples) == ("mean", True, 201)
    with pytest.warns(SamplingWarning, match="20 %"):
        info = check_sampling(t, sampling="resample")
    assert info.action == "resample"

    path = tmp_path / "j20.csv"
    TrialData.from_arrays(t, r=1.0 - t, T_d=t, theta_sw=t).to_csv(path)
    with pytest.warns(SamplingWarning, match="--sampling mean"):
        data = read_trial_data(path, sampling="mean")
    np.testing.assert_array_equal(data.time, t)
    with pytest.warns(SamplingWarning, match="--sampling resample"):
        data = read_trial_data(path, sampling="resample")
    grid = np.arange(201) * 0.01
    np.testing.assert_allclose(data.time, grid, atol=1e-15)
    np.testing.assert_allclose(data.r, 1.0 - grid, rtol=0, atol=1e-14)

    # forced resampling of a clean record: no warning, same grid
    u = np.arange(11) * 0.1
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        info = check_sampling(u, sampling="resample")
        assert check_sampling(u, sampling="auto").action == "mean"
    assert (info.action, info.jitter) == ("resample", pytest.approx(0.0, abs=1e-12))


def test_resample_uniform_linear():
    t = np.array([0.0, 0.3, 0.9, 1.0, 1.7, 2.0])
    grid, out = resample_uniform(t, {"a": 1.0 + 2.0 * t, "b": -t}, 0.5)
    np.testing.assert_array_equal(grid, [0.0, 0.5, 1.0, 1.5, 2.0])
    np.testing.assert_allclose(out["a"], 1.0 + 2.0 * grid, rtol=1e-15)
    np.testing.assert_allclose(out["b"], -grid, rtol=1e-15)
    assert list(out) == ["a", "b"]


def test_stated_dt_kept_or_overruled(tmp_path):
    rows = good_rows(21, dt=0.1)
    path = write_csv(tmp_path / "ok.csv", COLS, rows, ["# dt: 0.1"])
    data = read_trial_data(path)
    assert data.dt == 0.1  # exactly the stated value
    assert "stated_dt" not in data.metadata["sampling"]
    path = write_csv(tmp_path / "wrong.csv", COLS, rows, ["# dt: 0.2"])
    data = read_trial_data(path)
    assert data.dt == pytest.approx(0.1, rel=1e-12)
    assert data.metadata["sampling"]["stated_dt"] == 0.2
    assert "measured mean" in data.metadata["sampling"]["note"]


def test_check_sampling_bad_time():
    with pytest.raises(DataError, match="fewer than 2 samples"):
        check_sampling([1.0])
    with pytest.raises(DataError, match="row 3: time is not strictly increasing"):
        check_sampling([0.0, 1.0, 0.5], source="s")


# ----------------------------------------------------------------------------
# atomic writes
# ----------------------------------------------------------------------------


@pytest.mark.parametrize("ext", [".csv", ".mat"])
def test_write_into_missing_directory(tmp_path, ext):
    target = tmp_path / "no_such_dir" / f"trial{ext}"
    with pytest.raises(DataError) as info:
        write_trial_data(make_trial(), target)
    assert "\n" not in str(info.value)
    assert str(target) in str(info.value)
    assert not (tmp_path / "no_such_dir").exists()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("ext", [".csv", ".mat"])
def test_write_leaves_no_temp_files(tmp_path, ext):
    data = make_trial()
    path = tmp_path / f"trial{ext}"
    write_trial_data(data, path)
    write_trial_data(data, path)  # overwrite
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"trial{ext}"]


def test_failed_write_keeps_old_file(tmp_path):
    path = tmp_path / "trial.csv"
    make_trial().to_csv(path)
    before = path.read_bytes()
    bad = make_trial()
    bad.metadata["extra"] = object()  # not JSON-serialisable
    with pytest.raises(DataError, match="metadata 'extra'"):
        bad.to_csv(path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["trial.csv"]
