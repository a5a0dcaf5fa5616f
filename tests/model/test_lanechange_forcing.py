"""Lane-change forcing function (steerfeel.lanechange.forcing).

Sources: "000" = "A Simple State-Space Model of Human Driver Applicable to
Windy Conditions" (sections 1, 3: lane changes at defined intervals, a step
in the desired lane; section 5: the first two lane changes are removed);
"001" = "Comparison of Direct and Indirect Identification of a Human Driver
Model" (section III.A, same experiment).
"""

import dataclasses

import numpy as np
import pytest

from steerfeel.errors import ParameterError
from steerfeel.lanechange.forcing import LaneSequence, lane_sequence, trim_start

TS = 0.01


def switch_indices(lane):
    return np.flatnonzero(np.diff(lane)) + 1


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_two_lanes_alternate_with_bounded_holds(seed):
    seq = lane_sequence(300.0, TS, seed=seed)
    n = round(300.0 / TS)
    assert seq.time.shape == seq.lane.shape == (n,)
    np.testing.assert_array_equal(seq.time, np.arange(n) * TS)
    assert seq.lane_width == 3.5
    # starts at lane centre 0; only lane centres 0 and 3.5 m
    assert seq.lane[0] == 0.0
    assert set(np.unique(seq.lane)) == {0.0, 3.5}
    # steps (000: the forcing function is a step in desired lane), alternating
    k = switch_indices(seq.lane)
    assert np.all(np.abs(np.diff(seq.lane)[k - 1]) == 3.5)
    np.testing.assert_array_equal(seq.lane[k], np.where(np.arange(len(k)) % 2 == 0, 3.5, 0.0))
    # holds (first one from t = 0) within (6, 12) s
    holds = np.diff(np.concatenate([[0.0], seq.change_times]))
    assert np.all(holds >= 6.0 - 1e-9) and np.all(holds <= 12.0 + 1e-9)
    # and nothing longer than the maximum hold after the last change
    assert seq.time[-1] - (seq.change_times[-1] if len(k) else 0.0) < 12.0
    assert 300 / 12 - 1 <= len(k) <= 300 / 6


@pytest.mark.parametrize("seed", [0, 5])
def test_change_times_consistent_with_lane(seed):
    seq = lane_sequence(200.0, TS, hold=(3.0, 7.5), seed=seed)
    k = switch_indices(seq.lane)
    # each change is a sample instant; the lane switches exactly there and nowhere else
    np.testing.assert_array_equal(seq.change_times, seq.time[k])
    assert np.all(np.diff(seq.change_times) > 0)
    for _i, ki in enumerate(k):
        assert seq.lane[ki] != seq.lane[ki - 1]
    # piecewise constant: the desired lane at t is set by the last change <= t
    idx = np.searchsorted(seq.change_times, seq.time, side="right")
    levels = np.concatenate([[0.0], seq.lane[k]])
    np.testing.assert_array_equal(seq.lane, levels[idx])


def test_holds_cover_the_range_uniformly():
    # holds are uniform on [6, 12] s (on the sample grid): mean 9 s, spread of a uniform
    seq = lane_sequence(20_000.0, 0.05, seed=42)
    holds = np.diff(np.concatenate([[0.0], seq.change_times]))
    assert holds.min() < 6.1 and holds.max() > 11.9
    m = len(holds)
    assert abs(holds.mean() - 9.0) < 5 * np.sqrt(3.0) / np.sqrt(m)  # std of U(6, 12) = sqrt(3)
    assert holds.std() == pytest.approx(np.sqrt(3.0), rel=0.1)


def test_fixed_hold():
    seq = lane_sequence(50.0, TS, hold=(8.0, 8.0), seed=0)
    np.testing.assert_allclose(seq.change_times, [8.0, 16.0, 24.0, 32.0, 40.0, 48.0], atol=1e-12)


@pytest.mark.parametrize("n_lanes", [3, 4])
def test_more_lanes_move_to_adjacent_lane(n_lanes):
    seq = lane_sequence(3000.0, 0.05, n_lanes=n_lanes, lane_width=3.75, seed=3)
    centres = 3.75 * np.arange(n_lanes)
    assert set(np.unique(seq.lane)) == set(centres)  # every lane visited in a long record
    k = switch_indices(seq.lane)
    np.testing.assert_allclose(np.abs(np.diff(seq.lane)[k - 1]), 3.75)  # adjacent only
    assert seq.lane.min() == 0.0 and seq.lane.max() == centres[-1]
    # from an interior lane both neighbours occur
    prev, new = seq.lane[k - 1], seq.lane[k]
    interior = prev == 3.75
    assert np.any(new[interior] > 3.75) and np.any(new[interior] < 3.75)


def test_determinism_and_prefix():
    a = lane_sequence(120.0, TS, seed=9)
    b = lane_sequence(120.0, TS, seed=9)
    np.testing.assert_array_equal(a.lane, b.lane)
    np.testing.assert_array_equal(a.change_times, b.change_times)
    c = lane_sequence(240.0, TS, seed=9)  # a longer record extends a shorter one
    np.testing.assert_array_equal(c.lane[: len(a.lane)], a.lane)
    assert not np.array_equal(a.change_times, lane_sequence(120.0, TS, seed=10).change_times)


def test_immutable():
    seq = lane_sequence(30.0, TS, seed=0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        seq.lane = None
    with pytest.raises(ValueError):
        seq.lane[0] = 1.0


def test_short_record_without_changes():
    seq = lane_sequence(5.0, TS, seed=0)
    assert seq.change_times.shape == (0,) and not np.any(seq.lane)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(duration=0.0), r"^lane_sequence: duration = 0.0 must be finite and > 0$"),
        (dict(duration=float("inf")), r"^lane_sequence: duration = inf"),
        (dict(duration=0.004), r"^lane_sequence: duration = 0.004 s is shorter than half a sample"),
        (dict(Ts=-1.0), r"^lane_sequence: Ts = -1.0"),
        (dict(Ts="x"), r"^lane_sequence: Ts = 'x' is not a number$"),
        (dict(lane_width=0), r"^lane_sequence: lane_width = 0"),
        (dict(hold=(12.0, 6.0)), r"^lane_sequence: hold = \(12.0, 6.0\) needs finite 0 < min <= max"),
        (dict(hold=(0.0, 6.0)), r"^lane_sequence: hold = \(0.0, 6.0\)"),
        (dict(hold=6.0), r"^lane_sequence: hold = 6.0 must be a pair"),
        (dict(hold=(1.0, 2.0, 3.0)), r"^lane_sequence: hold = \(1.0, 2.0, 3.0\) must be a pair"),
        (dict(hold=(0.011, 0.019)), r"^lane_sequence: hold = \(0.011, 0.019\) contains no multiple of Ts"),
        (dict(n_lanes=1), r"^lane_sequence: n_lanes = 1 must be an integer >= 2$"),
        (dict(n_lanes=2.0), r"^lane_sequence: n_lanes = 2.0 must be an integer"),
        (dict(seed=-1), r"^lane_sequence: seed = -1 must be an integer >= 0$"),
        (dict(seed=None), r"^lane_sequence: seed = None"),
    ],
)
def test_lane_sequence_errors(kwargs, match):
    args = dict(duration=60.0, Ts=TS, seed=0) | kwargs
    with pytest.raises(ParameterError, match=match) as info:
        lane_sequence(args.pop("duration"), args.pop("Ts"), **args)
    assert "\n" not in str(info.value)


def test_seed_is_required():
    with pytest.raises(TypeError):
        lane_sequence(60.0, TS)


# ------------------------------------------------------------------ trim_start, 000 section 5


def test_trim_start_halfway_after_second_change():
    # 000 section 5: the first two lane changes are removed; the kept part starts
    # halfway between change 2 and change 3
    assert trim_start([8.0, 17.0, 25.0, 33.0]) == pytest.approx(21.0)
    assert trim_start([8.0, 17.0, 25.0], n_removed=1) == pytest.approx(12.5)
    assert trim_start([8.0, 17.0, 25.0], n_removed=0) == 0.0
    assert trim_start(np.array([8.0, 17.0, 25.0])) == pytest.approx(21.0)


def test_trim_start_of_a_sequence():
    seq = lane_sequence(120.0, TS, seed=4)
    t0 = trim_start(seq)
    ct = seq.change_times
    assert t0 == pytest.approx(0.5 * (ct[1] + ct[2]))
    # the kept part contains no removed change, and every later change
    assert ct[1] < t0 < ct[2]
    assert np.sum(ct >= t0) == len(ct) - 2
    assert isinstance(t0, float)


@pytest.mark.parametrize(
    "args,kwargs,match",
    [
        (([8.0, 17.0],), {}, r"^trim_start: n_removed = 2 needs at least 3 lane changes, got 2$"),
        (([],), dict(n_removed=1), r"^trim_start: n_removed = 1 needs at least 2 lane changes, got 0$"),
        (([8.0, 17.0, 25.0],), dict(n_removed=-1), r"^trim_start: n_removed = -1 must be an integer >= 0$"),
        (([8.0, 17.0, 25.0],), dict(n_removed=1.5), r"^trim_start: n_removed = 1.5"),
        (([17.0, 8.0, 25.0],), {}, r"^trim_start: change times must be finite and strictly increasing$"),
        (([8.0, float("nan"), 25.0],), {}, r"^trim_start: change times must be finite"),
        ((["a", "b"],), {}, r"^trim_start: expected a LaneSequence or an array of change times"),
    ],
)
def test_trim_start_errors(args, kwargs, match):
    with pytest.raises(ParameterError, match=match):
        trim_start(*args, **kwargs)


def test_trim_start_needs_one_change_after_the_removed_ones():
    seq = lane_sequence(20.0, TS, seed=0)  # 1 to 3 changes in 20 s
    m = len(seq.change_times)
    assert 1 <= m <= 3
    with pytest.raises(ParameterError, match=rf"needs at least {m + 1} lane changes, got {m}$"):
        trim_start(seq, n_removed=m)
    assert trim_start(seq, n_removed=m - 1) >= 0.0


def test_lane_sequence_constructed_directly():
    seq = LaneSequence([0.0, 0.1, 0.2], [0, 0, 3], [0.2], 3)
    assert seq.lane.dtype == float and seq.lane_width == 3.0
    assert not seq.change_times.flags.writeable
    assert trim_start(seq, n_removed=0) == 0.0
