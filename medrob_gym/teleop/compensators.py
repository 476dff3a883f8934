"""Delay compensators for teleoperation: a play-out buffer, a Smith-predictor-style scheme and
minimum-jerk intention prediction.

They work on the stream of received master samples (mm) and their packet ages, the only master
measurements a real replicator has; :mod:`medrob_gym.baselines.teleop` turns them (with the
tremor cancellers of :mod:`medrob_gym.teleop.tremor`) into ``MedRob/Teleop-v0`` agents.

The Smith-predictor-style scheme: an internal constant-velocity model of the master (filterpy
Kalman filter) is updated only when a *new* packet arrives, and its output is moved forward by
the packet's *measured* age (timestamps), so jitter and packet loss are compensated too:
``setpoint = x_model(t_sent) + v_model * (age + lead)``, i.e. the newest sample plus the
model's motion since it was sent (the Smith structure: model now minus model delayed, added to
the delayed measurement).
"""

from __future__ import annotations

import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter
from scipy import signal

from medrob_gym.teleop.master import minimum_jerk
from medrob_gym.teleop.tremor import _sosfilt_sample

__all__ = ["JitterBuffer", "MinJerkCompensator", "SmithCompensator"]


class JitterBuffer:
    """Play-out (jitter) buffer: turns the jittery, hold-last packet stream into a regular one.

    Packets carry their send time (``info["master_age_ms"]`` gives it). The buffer plays out,
    at control step ``k``, the master position at send time ``k - delay_steps`` (``delay_steps``
    = the channel's largest delay ``delay + jitter``, so by then every packet that will be seen
    has arrived), interpolating linearly between the packets it saw (packets overtaken by a
    newer one, or lost, are never seen). The price is the extra latency ``jitter`` - the classic
    trade of VoIP and teleoperation receivers.
    """

    def __init__(self, delay_steps: int) -> None:
        self.delay_steps = int(delay_steps)
        self.reset()

    def reset(self) -> None:
        self.times_: list[float] = []  # send steps of the packets seen, increasing
        self.values_: list[np.ndarray] = []
        self.step_ = 0

    def update(self, y: np.ndarray, age_steps: float) -> np.ndarray:
        """Newest packet ``y`` (d,) of age ``age_steps``; returns the sample played out now."""
        sent = self.step_ - age_steps
        if not self.times_ or sent > self.times_[-1] + 1e-9:
            self.times_.append(sent)
            self.values_.append(np.array(y, dtype=np.float64))
        t = self.step_ - self.delay_steps
        self.step_ += 1
        times = self.times_
        # drop packets that can no longer be needed (keep one at or before t)
        while len(times) > 2 and times[1] <= t:
            times.pop(0)
            self.values_.pop(0)
        if t <= times[0] or len(times) == 1:
            return self.values_[0]
        w = min(1.0, (t - times[0]) / (times[1] - times[0]))
        return np.asarray(self.values_[0] + w * (self.values_[1] - self.values_[0]))


class SmithCompensator:
    """Smith-predictor-style delay compensation with timestamped packets (see module doc).

    The internal model is a constant-velocity Kalman filter per axis (filterpy):
    ``x = (p, v)``, ``F = [[1, dt], [0, 1]]``, ``Q = Q_discrete_white_noise(2, dt, q)`` (q in
    mm²/s⁴ ... as filterpy's var), ``H = [1, 0]``, ``R = r`` (mm²), stepped once per *new* packet
    with ``dt`` = the time between the packets' send times.

    Args:
        sample_rate_hz: control / packet rate (Hz).
        q: process-noise variance of the white-acceleration model.
        r: measurement-noise variance (mm²).
        lead_steps: extra prediction beyond the packet's age (control steps): the control period
            and the replicator's response lag.
    """

    def __init__(
        self, sample_rate_hz: float, *, q: float = 1.0, r: float = 1e-3, lead_steps: float = 1.0
    ) -> None:
        self.sample_rate_hz = float(sample_rate_hz)
        self.q = float(q)
        self.r = float(r)
        self.lead_steps = float(lead_steps)
        self.reset()

    def reset(self) -> None:
        self.kf_: list[KalmanFilter] | None = None
        self.sent_step_: float | None = None  # send time of the newest packet, in steps
        self.step_ = 0  # control steps seen

    def _filter(self, p0: float) -> KalmanFilter:
        kf = KalmanFilter(dim_x=2, dim_z=1)
        kf.x = np.array([[p0], [0.0]])
        kf.H = np.array([[1.0, 0.0]])
        kf.R = np.array([[self.r]])
        kf.P = np.diag([self.r, 100.0])
        return kf

    def update(self, y: np.ndarray, age_steps: float) -> np.ndarray:
        """Newest received sample ``y`` (d,) (mm) of age ``age_steps``; returns the setpoint."""
        sent = self.step_ - age_steps
        self.step_ += 1
        if self.kf_ is None:
            self.kf_ = [self._filter(float(v)) for v in y]
            self.sent_step_ = sent
        elif self.sent_step_ is not None and sent > self.sent_step_ + 1e-9:
            dt = (sent - self.sent_step_) / self.sample_rate_hz
            self.sent_step_ = sent
            for kf, z in zip(self.kf_, y, strict=True):
                # x- = F x, P- = F P F^T + Q;  K = P- H^T (H P- H^T + R)^-1;  x = x- + K (z - H x-)
                kf.F = np.array([[1.0, dt], [0.0, 1.0]])
                kf.Q = Q_discrete_white_noise(dim=2, dt=dt, var=self.q)
                kf.predict()
                kf.update(np.array([[float(z)]]))
        lead_s = (age_steps + self.lead_steps) / self.sample_rate_hz
        # the newest sample itself (not the model's smoothed position: smoothing it would add
        # lag) plus the model's motion since the sample was sent
        return np.array([float(z + kf.x[1, 0] * lead_s) for kf, z in zip(self.kf_, y, strict=True)])


class MinJerkCompensator:
    """Intention prediction with the human reaching model (Flash & Hogan 1985).

    Voluntary reaches are close to minimum-jerk: ``x(t) = x0 + D s((t - t0) / T)`` with
    ``s(u) = 10u^3 - 15u^4 + 6u^5``. Once a reach has started (speed over ``onset_mm_s``), the
    compensator fits ``(t0, T, D)`` to the samples seen so far -- a grid over the onset time
    ``t0`` and the duration ``T``, ``D`` by linear least squares for each -- and predicts the
    position ``lead`` samples ahead from the fitted reach; at rest it holds the newest sample
    (so it adds no noise). Early in a reach only ``D / T^3`` is identifiable, so until
    ``min_progress`` of it has been seen the prediction blends in a second fit with the
    duration fixed to the typical ``prior_duration_s``. Hand-written: no library fits
    minimum-jerk reaches online.

    Args:
        sample_rate_hz: sample rate of the input stream (Hz).
        onset_mm_s: speed (over a 50 ms baseline) at which a reach is detected (mm/s).
        durations_s: grid of reach durations (s).
        onset_window_s: how far before the detection the onset may lie (s).
        refit_every: refit the reach every this many samples.
        min_progress: fraction of the fitted reach seen from which the free fit is trusted
            alone (from half of it on, the free fit is blended in linearly).
        prior_duration_s: the typical reach duration used early in a reach (s).
        smooth_hz: cut-off of the 2nd-order Butterworth low-pass (scipy.signal) applied to the
            correction (prediction - newest sample), which otherwise jumps at every refit and
            mode switch and would put high-frequency motion on the replicator.
    """

    def __init__(
        self,
        sample_rate_hz: float,
        *,
        onset_mm_s: float = 0.5,
        durations_s: tuple[float, float, float] = (0.6, 4.0, 0.1),
        onset_window_s: float = 0.4,
        refit_every: int = 4,
        min_progress: float = 0.3,
        smooth_hz: float = 1.5,
        prior_duration_s: float = 2.0,
    ) -> None:
        self.sample_rate_hz = float(sample_rate_hz)
        self.onset_mm_s = float(onset_mm_s)
        self.durations_s = durations_s
        self.onset_window_s = float(onset_window_s)
        self.refit_every = int(refit_every)
        self.min_progress = float(min_progress)
        self.smooth_hz = float(smooth_hz)
        self._sos = signal.butter(2, self.smooth_hz, fs=self.sample_rate_hz, output="sos")
        lo, hi, step = durations_s
        self._durations = np.arange(lo, hi + 1e-9, step) * self.sample_rate_hz  # in samples
        self.prior_duration_s = float(prior_duration_s)
        self._prior_T = self._durations[
            np.argmin(np.abs(self._durations - self.prior_duration_s * self.sample_rate_hz))
        ]
        self._lag = max(1, round(0.05 * self.sample_rate_hz))  # velocity baseline (samples)
        self.reset()

    def reset(self) -> None:
        self.buf_: list[np.ndarray] = []  # recent samples (the newest last)
        self.k_ = 0  # samples seen
        self.moving_ = False
        self.onset_k_ = 0  # detection sample of the current reach
        self.x0_ = np.zeros(0)
        self.unseen_ = False  # the current reach started before the first sample
        self.fit_: tuple[float, float, np.ndarray] | None = None  # (t0, T, D), samples / mm
        self.fit_prior_: tuple[float, float, np.ndarray] = (0.0, 1.0, np.zeros(0))  # T = prior
        self.zi_: np.ndarray | None = None  # state of the correction's low-pass
        self._keep = int(5.0 * self.sample_rate_hz)

    def _fit(self) -> None:
        k_now = self.k_ - 1
        rate = self.sample_rate_hz
        if self.unseen_:  # the reach began before the first sample: onset and start unknown
            start = self.onset_k_ - int(self._durations[-1])
            t0_step = max(1, round(0.1 * rate))
        else:
            start = self.onset_k_ - int(self.onset_window_s * rate)
            t0_step = max(1, round(0.04 * rate))
        first = max(0, len(self.buf_) - (k_now - max(0, start) + 1))
        x = np.array(self.buf_[first::2]) - self.x0_  # every 2nd sample is plenty
        t = k_now - (len(self.buf_) - 1 - np.arange(first, len(self.buf_), 2))
        t0s = np.arange(start, self.onset_k_ + 1, t0_step)
        cand_t0 = np.repeat(t0s, self._durations.size)
        cand_T = np.tile(self._durations, t0s.size)
        u = np.clip((t[None, :] - cand_t0[:, None]) / cand_T[:, None], 0.0, 1.0)
        sv = minimum_jerk(u)  # (C, n) minimum-jerk profiles
        ss = np.sum(sv * sv, axis=1)
        b = sv @ x  # (C, d)
        if not self.unseen_:
            # x - x0 = D s: D = b / ss; residual = sum |x - x0|^2 - |b|^2 / ss
            ss = np.maximum(ss, 1e-12)
            gain = np.sum(b * b, axis=1) / ss
            coef = b / ss[:, None]  # D of each candidate
        else:
            # x - x0_guess = c + D s, (c, D) by least squares for each candidate:
            # [n S1; S1 S2] [c; D] = [Sx; Ssx], residual reduction = c Sx + D Ssx
            n = float(x.shape[0])
            s1 = np.sum(sv, axis=1)
            sx = np.sum(x, axis=0)
            det = np.maximum(n * ss - s1 * s1, 1e-12)
            c = (ss[:, None] * sx[None, :] - s1[:, None] * b) / det[:, None]
            dd = (n * b - s1[:, None] * sx[None, :]) / det[:, None]
            gain = np.sum(c * sx[None, :] + dd * b, axis=1)
            coef = dd
        best = int(np.argmax(gain))
        is_prior = cand_T == self._prior_T
        prior = int(np.flatnonzero(is_prior)[np.argmax(gain[is_prior])])
        self.fit_ = (float(cand_t0[best]), float(cand_T[best]), coef[best])
        self.fit_prior_ = (float(cand_t0[prior]), float(cand_T[prior]), coef[prior])

    def update(self, y: np.ndarray, lead: float) -> np.ndarray:
        """Newest sample ``y`` (d,) (mm); returns the prediction ``lead`` samples ahead."""
        y = np.asarray(y, dtype=np.float64)
        c = self._correction(y, lead)
        if self.zi_ is None:
            self.zi_ = np.zeros((self._sos.shape[0], 2, y.shape[0]))
        return np.asarray(y + _sosfilt_sample(self._sos, self.zi_, c))

    def _correction(self, y: np.ndarray, lead: float) -> np.ndarray:
        """Raw prediction minus the newest sample (mm)."""
        self.buf_.append(y)
        if len(self.buf_) > self._keep:
            del self.buf_[: len(self.buf_) - self._keep]
        self.k_ += 1
        k_now = self.k_ - 1
        if len(self.buf_) <= self._lag:
            return np.zeros_like(y)
        v = (y - self.buf_[-1 - self._lag]) * (self.sample_rate_hz / self._lag)
        speed = float(np.hypot(*v)) if v.size == 2 else float(np.linalg.norm(v))
        if not self.moving_:
            if speed < self.onset_mm_s:
                return np.zeros_like(y)
            self.moving_ = True
            self.onset_k_ = k_now
            # moving from the first samples on: the reach's onset was never seen
            self.unseen_ = k_now <= 2 * self._lag
            rest = self.buf_[-1 - self._lag - min(20, len(self.buf_) - 1 - self._lag) : -self._lag]
            self.x0_ = np.mean(rest, axis=0) if rest else self.buf_[-1 - self._lag]
            self.fit_ = None
        if (k_now - self.onset_k_) % self.refit_every == 0 or self.fit_ is None:
            self._fit()
        assert self.fit_ is not None
        t0, dur, _ = self.fit_
        progress = (k_now - t0) / dur
        if progress > 1.0 and speed < 0.5 * self.onset_mm_s:
            self.moving_ = False  # the reach is over: back to rest
            return np.zeros_like(y)
        # early in a reach its duration is not yet identifiable (only D / T^3 is): blend from
        # the fit with the typical duration to the free fit as the reach unfolds
        w = min(1.0, max(0.0, progress / self.min_progress - 0.5))
        c = w * self._reach_motion(self.fit_, k_now, lead)
        if w < 1.0:
            c = c + (1.0 - w) * self._reach_motion(self.fit_prior_, k_now, lead)
        return c

    @staticmethod
    def _reach_motion(fit: tuple[float, float, np.ndarray], k_now: int, lead: float) -> np.ndarray:
        """Motion of the fitted reach from now to ``lead`` samples ahead (mm)."""
        t0, dur, d = fit
        # minimum_jerk() on plain floats: the NumPy call costs ~10x more per sample
        u = min(1.0, max(0.0, (k_now + lead - t0) / dur))
        u_now = min(1.0, max(0.0, (k_now - t0) / dur))
        s_ahead = u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
        s_now = u_now * u_now * u_now * (10.0 + u_now * (-15.0 + 6.0 * u_now))
        return np.asarray(d * (s_ahead - s_now))
