"""The chunk executor: scheduling, 1 kHz interpolation, ensembling and the stale watchdog."""

from __future__ import annotations

import numpy as np
import pytest

from bivla.errors import ConfigError
from services.controller.errors import ChunkRefused
from services.controller.robot.executor import ChunkExecutor, ExecutorConfig

DT = 0.01


def ramp(start_time: float, k: int, offset: float = 0.0) -> np.ndarray:
    """A chunk whose every value equals its row's target time (+ offset): easy to check."""
    times = start_time + DT * np.arange(1, k + 1) + offset
    return np.repeat(times[:, None], 15, axis=1)


def test_no_reference_before_the_first_chunk_and_a_request_is_due() -> None:
    executor = ChunkExecutor()
    assert executor.reference(0.0) is None
    assert executor.needs_request(0.0)
    assert not executor.is_stale(0.0)


def test_reference_interpolates_linearly_between_100hz_slots() -> None:
    executor = ChunkExecutor()
    executor.add_chunk(0.0, DT, ramp(0.0, 50), now=0.0)
    for now in (0.0105, 0.0137, 0.2049, 0.31):
        ref = executor.reference(now)
        assert ref.shape == (3, 5)
        np.testing.assert_allclose(ref, now, atol=1e-12)


def test_before_the_first_row_the_first_target_holds() -> None:
    executor = ChunkExecutor()
    executor.add_chunk(0.5, DT, ramp(0.5, 10), now=0.5)
    np.testing.assert_allclose(executor.reference(0.5), 0.51)


def test_after_the_last_row_the_last_target_holds_and_it_is_stale() -> None:
    executor = ChunkExecutor()
    executor.add_chunk(0.0, DT, ramp(0.0, 10), now=0.0)
    np.testing.assert_allclose(executor.reference(0.5), 0.10)
    assert executor.is_stale(0.5)


def test_next_request_is_due_when_few_targets_are_left() -> None:
    executor = ChunkExecutor(ExecutorConfig(requery_s=0.2))
    executor.mark_requested()
    assert not executor.needs_request(0.0)  # one in flight
    executor.add_chunk(0.0, DT, ramp(0.0, 50), now=0.0)
    assert not executor.needs_request(0.29)  # 0.21 s left
    assert executor.needs_request(0.31)  # 0.19 s left


def test_without_ensembling_a_new_chunk_replaces_the_future_of_the_old_one() -> None:
    executor = ChunkExecutor(ExecutorConfig(ensemble=False))
    executor.add_chunk(0.0, DT, ramp(0.0, 50), now=0.0)
    executor.add_chunk(0.3, DT, ramp(0.3, 50, offset=100.0), now=0.3)
    np.testing.assert_allclose(executor.reference(0.4), 100.4)
    assert executor.remaining_s(0.3) == pytest.approx(0.5)


def test_temporal_ensembling_weights_older_predictions_as_act_does() -> None:
    m = 0.5
    executor = ChunkExecutor(ExecutorConfig(ensemble=True, ensemble_m=m))
    executor.add_chunk(0.0, DT, ramp(0.0, 50), now=0.0)
    executor.add_chunk(0.1, DT, ramp(0.1, 50, offset=1.0), now=0.1)
    w_old, w_new = 1.0, np.exp(-m)
    expected = (w_old * 0.2 + w_new * 1.2) / (w_old + w_new)
    np.testing.assert_allclose(executor.reference(0.2), expected)
    # slots only the newer chunk covers take its value
    np.testing.assert_allclose(executor.reference(0.55), 1.55)
    # a third prediction of a slot already read changes its value (no stale merge)
    executor.add_chunk(0.15, DT, ramp(0.15, 50, offset=2.0), now=0.15)
    w_third = np.exp(-2 * m)
    expected = (w_old * 0.2 + w_new * 1.2 + w_third * 2.2) / (w_old + w_new + w_third)
    np.testing.assert_allclose(executor.reference(0.2), expected)


def test_stale_when_no_chunk_arrives_in_time() -> None:
    executor = ChunkExecutor(ExecutorConfig(stale_timeout_s=0.25))
    executor.add_chunk(0.0, DT, ramp(0.0, 100), now=0.0)
    assert not executor.is_stale(0.2)
    assert executor.is_stale(0.26)


def test_bad_chunks_are_refused() -> None:
    executor = ChunkExecutor()
    with pytest.raises(ChunkRefused, match="NaN or infinite"):
        executor.add_chunk(0.0, DT, np.full((5, 15), np.nan), now=0.0)
    executor.add_chunk(0.0, DT, ramp(0.0, 5), now=0.0)
    with pytest.raises(ChunkRefused, match="dt"):
        executor.add_chunk(0.0, 0.02, ramp(0.0, 5), now=0.0)


@pytest.mark.parametrize(
    ("dt", "why"),
    [
        (0.0, "must be finite, > 0"),
        (-0.01, "must be finite, > 0"),
        (float("nan"), "must be finite, > 0"),
        (float("inf"), "must be finite, > 0"),
        (1e300, "<= 1 s"),
        (0.0015, "not a whole number of 1 ms control periods"),
        (0.0005, "not a whole number of 1 ms control periods"),
    ],
)
def test_a_dt_off_the_control_grid_is_refused(dt: float, why: str) -> None:
    executor = ChunkExecutor()
    with pytest.raises(ChunkRefused, match=why):
        executor.add_chunk(0.0, dt, ramp(0.0, 5), now=0.0)
    assert executor.chunks_received == 0 and executor.reference(0.0) is None


def test_any_whole_number_of_periods_is_a_dt_then_the_episode_keeps_it() -> None:
    executor = ChunkExecutor()
    executor.add_chunk(0.0, 0.02, np.zeros((5, 15)), now=0.0)  # a 50 Hz policy
    with pytest.raises(ChunkRefused, match=r"differs from the episode's 0\.02 s"):
        executor.add_chunk(0.1, DT, np.ones((50, 15)), now=0.1)
    np.testing.assert_array_equal(executor.reference(0.05), np.zeros((3, 5)))  # unchanged
    assert executor.chunks_received == 1


@pytest.mark.parametrize(
    ("actions", "why"),
    [
        (np.zeros((5, 14)), r"shape \(5, 14\): expected \(k, 15\)"),
        (np.zeros(15), r"shape \(15,\)"),
        (np.zeros((0, 15)), "0 rows: 1 to 1000"),
        (np.zeros((1001, 15)), "1001 rows: 1 to 1000"),
        (np.full((5, 15), np.inf), "NaN or infinite"),
        ([[0.0] * 15], "shape None"),
    ],
)
def test_a_chunk_of_the_wrong_shape_size_or_values_is_refused(actions, why: str) -> None:
    executor = ChunkExecutor()
    with pytest.raises(ChunkRefused, match=why):
        executor.add_chunk(0.0, DT, actions, now=0.0)
    assert executor.chunks_received == 0


def test_the_row_bound_is_a_setting() -> None:
    executor = ChunkExecutor(ExecutorConfig(max_rows=20))
    executor.add_chunk(0.0, DT, ramp(0.0, 20), now=0.0)
    with pytest.raises(ChunkRefused, match="21 rows: 1 to 20"):
        executor.add_chunk(0.0, DT, ramp(0.0, 21), now=0.0)


def test_a_time_too_large_for_the_slot_grid_is_refused() -> None:
    executor = ChunkExecutor()
    with pytest.raises(ChunkRefused, match="time"):
        executor.add_chunk(1.7e308, DT, ramp(0.0, 5), now=0.0)


def test_reset_forgets_everything() -> None:
    executor = ChunkExecutor()
    executor.add_chunk(0.0, DT, ramp(0.0, 5), now=0.0)
    executor.reset()
    assert executor.reference(0.01) is None and executor.chunks_received == 0


def test_the_defaults_ask_every_tenth_of_a_second_and_merge_chunks() -> None:
    """The measured defaults (controller README, *Tuning the executor*)."""
    executor = ChunkExecutor()
    executor.add_chunk(0.0, DT, ramp(0.0, 50), now=0.0)
    assert not executor.needs_request(0.09) and executor.needs_request(0.11)
    executor.add_chunk(0.1, DT, ramp(0.1, 50, offset=1.0), now=0.11)
    w_new = np.exp(-0.01)  # m = 0.01: old and new weigh about the same
    np.testing.assert_allclose(executor.reference(0.2), (0.2 + w_new * 1.2) / (1 + w_new))


def test_config_is_validated() -> None:
    with pytest.raises(ConfigError, match="requery_s"):
        ExecutorConfig(requery_s=0).validate()
    with pytest.raises(ConfigError, match="max_rows"):
        ExecutorConfig(max_rows=0).validate()
    with pytest.raises(ConfigError, match="control_period_s"):
        ExecutorConfig(control_period_s=0).validate()


def test_short_chunks_are_requested_at_most_80_percent_early_not_every_tick() -> None:
    executor = ChunkExecutor(ExecutorConfig(requery_s=0.2))
    executor.add_chunk(0.0, DT, ramp(0.0, 10), now=0.0)  # 100 ms of targets
    assert not executor.needs_request(0.015)  # 85 ms left: more than 80 % of a chunk
    assert executor.needs_request(0.025)  # 75 ms left


def test_a_slow_policy_is_asked_early_enough_to_absorb_its_round_trip() -> None:
    """Realtime: requested at t=0, the chunk came 0.3 s later (sim time). With 0.5 s chunks,
    waiting for 0.2 s left would run dry; the executor asks with 1.5 x 0.3 s left instead."""
    executor = ChunkExecutor(ExecutorConfig(requery_s=0.2, latency_factor=1.5))
    executor.mark_requested(0.0)
    executor.add_chunk(0.0, DT, ramp(0.0, 50), now=0.3)  # targets up to 0.50 s
    assert executor.latencies == pytest.approx((0.3,))
    assert not executor.needs_request(0.04)  # 0.46 s left > 0.45 s
    assert executor.needs_request(0.06)  # 0.44 s left


def test_in_lockstep_the_round_trip_is_zero_and_changes_nothing() -> None:
    executor = ChunkExecutor(ExecutorConfig(requery_s=0.2))
    executor.mark_requested(0.0)
    executor.add_chunk(0.0, DT, ramp(0.0, 50), now=0.0)
    assert executor.latencies == (0.0,)
    assert not executor.needs_request(0.29) and executor.needs_request(0.31)


def test_the_latency_margin_never_exceeds_a_chunk() -> None:
    executor = ChunkExecutor(ExecutorConfig(requery_s=0.2, latency_factor=1.5))
    executor.mark_requested(0.0)
    executor.add_chunk(0.0, DT, ramp(0.0, 50), now=0.45)  # 0.675 s margin > 0.5 s chunk
    assert executor.needs_request(0.46)  # asks at once, as often as the policy answers
    executor.mark_requested(0.46)
    assert not executor.needs_request(0.47)  # but never with one in flight


def test_the_stale_reason_says_which_way_the_chunks_were_late() -> None:
    executor = ChunkExecutor(ExecutorConfig(stale_timeout_s=1.0))
    executor.add_chunk(0.0, DT, ramp(0.0, 50), now=0.0)
    assert executor.is_stale(0.6) and "ran out" in executor.stale_reason(0.6)
    assert "within 1 s" in executor.stale_reason(1.2)


class ScanCountingSlots(dict):
    """A slot table that counts every walk over its slots (iteration, keys, values, items)."""

    def __init__(self, *args) -> None:
        super().__init__(*args)
        self.scans = 0

    def __iter__(self):
        self.scans += 1
        return super().__iter__()

    def keys(self):
        self.scans += 1
        return super().keys()

    def values(self):
        self.scans += 1
        return super().values()

    def items(self):
        self.scans += 1
        return super().items()


def test_the_per_tick_calls_never_walk_the_slots() -> None:
    """A tick's cost does not grow with the chunk: reference, remaining_s, needs_request and
    is_stale read the first and last slot, not every one (a 200,000-row chunk once slowed the
    loop to 140 ticks a second)."""
    executor = ChunkExecutor(ExecutorConfig(stale_timeout_s=20.0))
    executor.add_chunk(0.0, DT, ramp(0.0, 1000), now=0.0)
    slots = executor._slots = ScanCountingSlots(executor._slots)
    for tick in range(0, 10_000, 7):
        now = tick * 0.001
        np.testing.assert_allclose(executor.reference(now), max(now, DT), atol=1e-9)
        assert executor.remaining_s(now) == pytest.approx(10.0 - now)
        executor.needs_request(now)
        assert not executor.is_stale(now)
    assert slots.scans == 0


def test_a_late_chunk_that_leaves_a_gap_replaces_the_old_slots() -> None:
    """Realtime, a slow reply: the targets ran out at 0.59 s and the next chunk answers an
    observation at 0.6 s. The slot between them was never filled; the reference once looked it
    up (KeyError on the loop thread). The new chunk's first target holds until its first row."""
    executor = ChunkExecutor()
    executor.add_chunk(0.09, DT, ramp(0.09, 50), now=0.09)
    executor.add_chunk(0.6, DT, ramp(0.6, 50), now=0.6)
    np.testing.assert_allclose(executor.reference(0.6005), 0.61)
    np.testing.assert_allclose(executor.reference(0.655), 0.655, atol=1e-12)
    assert executor.remaining_s(0.6) == pytest.approx(0.5)


def test_a_chunk_for_an_earlier_time_than_the_stored_ones_replaces_them() -> None:
    executor = ChunkExecutor()
    executor.add_chunk(1.0, DT, ramp(1.0, 10), now=0.0)
    executor.add_chunk(0.0, DT, ramp(0.0, 10), now=0.0)  # slots 1..10, the others 101..110
    np.testing.assert_allclose(executor.reference(0.5), 0.10)
    assert executor.remaining_s(0.0) == pytest.approx(0.1)
