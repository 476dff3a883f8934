"""The master -> replicator communication channel: motion scaling, delay with jitter, packet loss.

One packet per master sample (period ``1 / sample_rate_hz``). Packet ``s`` is sent at
``t = s / rate`` carrying the *scaled* master position ``scale * x_master[s]``, and arrives after
``delay_ms + U(0, jitter_ms)`` (independent per packet), i.e. it is usable from control step
``s + ceil(delay / period)`` on. With jitter packets can overtake each other; the replicator
always uses the newest packet (highest send index) that has arrived so far and *holds* it until
a newer one comes (hold-last). Each packet is lost with probability ``loss_prob`` (also
hold-last). Before any packet has arrived the replicator holds packet 0 (the handshake pose).

The channel is a stream, like :class:`~medrob_gym.teleop.master.MasterSimulator`:
:meth:`TeleopChannel.transmit` takes the next block of master samples and returns what the
replicator has received at each of those control steps. Arrival bookkeeping is vectorised per
block, so a control step costs nothing.
"""

from __future__ import annotations

import math

import numpy as np

from medrob_gym._validation import as_finite_array, check_in_range, check_positive
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.typing import BoolArray, FloatArray, IntArray

__all__ = ["TeleopChannel"]


def _grown(arr: np.ndarray, size: int, fill: float | int) -> np.ndarray:
    """``arr`` enlarged (capacity doubling) to hold at least ``size`` rows; new rows = fill."""
    if size <= arr.shape[0]:
        return arr
    new = np.full((max(size, 2 * arr.shape[0]), *arr.shape[1:]), fill, dtype=arr.dtype)
    new[: arr.shape[0]] = arr
    return new


class TeleopChannel:
    """Scaling + delay + jitter + packet loss, with hold-last at the receiver.

    Args:
        scale: motion scaling factor replicator/master (0.2 = 5:1, the dVRK default).
        delay_ms: fixed one-way delay (ms), 0-500.
        jitter_ms: each packet is additionally delayed by U(0, jitter_ms) (ms), 0-500.
        loss_prob: probability that a packet is lost, in [0, 0.9].
        sample_rate_hz: packet (= master sample = control) rate.
    """

    def __init__(
        self,
        *,
        scale: float = 0.2,
        delay_ms: float = 100.0,
        jitter_ms: float = 10.0,
        loss_prob: float = 0.0,
        sample_rate_hz: float = 200.0,
    ) -> None:
        self.scale = check_positive(scale, "scale")
        self.delay_ms = check_in_range(delay_ms, "delay_ms", 0.0, 500.0)
        self.jitter_ms = check_in_range(jitter_ms, "jitter_ms", 0.0, 500.0)
        self.loss_prob = check_in_range(loss_prob, "loss_prob", 0.0, 0.9)
        self.sample_rate_hz = check_positive(sample_rate_hz, "sample_rate_hz")
        self.reset()

    @property
    def period_ms(self) -> float:
        return 1000.0 / self.sample_rate_hz

    @property
    def min_delay_steps(self) -> int:
        """Age (control steps) of a packet delayed by exactly ``delay_ms``."""
        return self._steps(self.delay_ms)

    @property
    def max_delay_steps(self) -> int:
        """Age (control steps) of a packet delayed by ``delay_ms + jitter_ms``."""
        return self._steps(self.delay_ms + self.jitter_ms)

    @property
    def mean_delay_steps(self) -> float:
        """Mean packet delay in control steps, ``(delay_ms + jitter_ms / 2) / period_ms``."""
        return (self.delay_ms + self.jitter_ms / 2.0) / self.period_ms

    def _steps(self, ms: float) -> int:
        # tolerance: 100 ms at 200 Hz is exactly 20 steps, not 21 by round-off
        return math.ceil(ms / self.period_ms - 1e-9)

    def reset(self, seed: int | np.random.Generator | None = None) -> None:
        """Empty the channel (no packet sent yet)."""
        root = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        # separate streams for delays and losses: results do not depend on the block sizes
        self._rng_delay, self._rng_loss = root.spawn(2)
        self.n_sent_ = 0
        #: payloads (scaled positions, mm) of all packets sent, by send index
        self.payload_ = np.zeros((0, 0))
        #: newest send index arriving at each control step (-1: none)
        self._best = np.full(1024, -1, dtype=np.int64)
        self._last_received = 0

    def transmit(self, master_mm: FloatArray) -> tuple[IntArray, FloatArray]:
        """Send the next ``n`` master samples (n, d) (mm), one per control step.

        Returns ``(index, received_mm)`` for those ``n`` control steps: the send index of the
        newest packet the replicator holds at each step, and its payload (scaled, mm).
        """
        x = as_finite_array(master_mm, "master_mm", ndim=2)
        n = x.shape[0]
        k0 = self.n_sent_
        if self.payload_.shape[1] != x.shape[1]:
            if k0:
                raise InvalidArgumentError(
                    f"master_mm: {x.shape[1]} axes, but this stream has "
                    f"{self.payload_.shape[1]}; call reset() before changing the dimension"
                )
            self.payload_ = np.zeros((1024, x.shape[1]))
        self.payload_ = _grown(self.payload_, k0 + n, 0.0)
        self.payload_[k0 : k0 + n] = self.scale * x
        sent = k0 + np.arange(n)
        delay_ms = self.delay_ms + self.jitter_ms * self._rng_delay.random(n)
        arrival = sent + np.ceil(delay_ms / self.period_ms - 1e-9).astype(np.int64)
        keep: BoolArray = np.asarray(self._rng_loss.random(n) >= self.loss_prob)
        if k0 == 0 and n:
            keep[0] = True  # the handshake pose always arrives
        self._best = _grown(self._best, int(arrival.max(initial=0)) + 1, -1)
        np.maximum.at(self._best, arrival[keep], sent[keep])
        # packets sent at step >= k0 + n arrive after it, so steps k0..k0+n-1 are final now
        idx = np.maximum.accumulate(np.maximum(self._best[k0 : k0 + n], self._last_received))
        if n:
            self._last_received = int(idx[-1])
        self.n_sent_ = k0 + n
        return idx, self.payload_[idx]
