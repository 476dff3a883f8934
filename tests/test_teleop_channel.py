"""Packet arrival in the teleoperation channel: whole control steps, rounded up, hold-last."""

from __future__ import annotations

import numpy as np
import pytest

from medrob_gym.teleop.channel import TeleopChannel


@pytest.mark.parametrize(
    "delay_ms, steps",
    [(100.0, 20), (101.0, 21), (104.9, 21), (0.0, 0)],  # 5 ms period: ceil(delay / period)
)
def test_a_packet_is_usable_from_the_first_step_after_it_arrives(
    delay_ms: float, steps: int
) -> None:
    ch = TeleopChannel(delay_ms=delay_ms, jitter_ms=0.0, sample_rate_hz=200.0, scale=0.2)
    ch.reset(seed=0)
    x = np.arange(60, dtype=float)[:, None]
    idx, received = ch.transmit(x)
    np.testing.assert_array_equal(idx, np.maximum(np.arange(60) - steps, 0))
    np.testing.assert_allclose(received[:, 0], 0.2 * idx)  # scaled payload of that packet
    assert ch.min_delay_steps == steps == ch.max_delay_steps


def test_arrival_does_not_depend_on_how_the_stream_is_cut_into_blocks() -> None:
    def run(blocks: list[int]) -> np.ndarray:
        ch = TeleopChannel(delay_ms=60.0, jitter_ms=30.0, loss_prob=0.2, sample_rate_hz=200.0)
        ch.reset(seed=3)
        x = np.random.default_rng(1).standard_normal((sum(blocks), 2))
        out, k = [], 0
        for b in blocks:
            out.append(ch.transmit(x[k : k + b])[0])
            k += b
        return np.concatenate(out)

    whole = run([300])
    np.testing.assert_array_equal(whole, run([1, 7, 92, 200]))
    assert np.all(np.diff(whole) >= 0)  # hold-last: never an older packet than before
    ages = np.arange(300) - whole
    assert ages[50:].min() >= 12 and ages[50:].max() >= 19  # 60-90 ms at 5 ms, plus losses
