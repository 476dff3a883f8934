"""``gru``: a small pre-trained recurrent network, adapted online, blended online with ``ridge``.

Four stages, all causal (the prediction made at sample ``n`` uses ``y[0..n]`` only):

1. **Normalised inputs, per axis.** The one-sample increment ``Δy[n] = y[n] - y[n-1]`` is
   divided by its running RMS ``s[n]`` (exponentially weighted, time constant
   ``scale_tau_s``), and the position's deviation from its running mean (time constant
   ``mean_tau_s``) by its running RMS; both are clipped to ±10 (:class:`CausalFeatures`). So the
   network is scale-free: the marker's offset (often hundreds of mm) and amplitude do not matter.
2. **The network** (:class:`GRUWeights`): one GRU layer (``hidden`` units, PyTorch's gate
   equations) runs over these two inputs, one sequence per axis (the same weights for every
   axis, so any number of axes works); a linear head maps its state to ``o_k[n] ≈ (y[n+k] -
   y[n]) / s[n]`` for every horizon ``k = 1..max_horizon`` at once. It was trained offline
   (:mod:`medrob_gym.predictors.gru_pretrain`) on the *train* split only: synthetic patients of
   ``split_rng("train", k)`` and the 12 ExtMarker train recordings — never a test recording.
3. **Online adaptation** (the policy): a ridge regression per axis learns the network's
   remaining error on the current signal. The regressor ``φ_a[n]`` of axis ``a`` holds its own
   GRU state and, of *every* axis (so the axes help each other, as in ``ridge``), the
   network's prediction ``o_h`` and the last ``taps`` normalised increments. The pair of
   sample ``n - h`` — regressor ``φ_a[n-h]``, target ``(y_a[n] - y_a[n-h]) / s_a[n-h] -
   o_h,a[n-h]`` — becomes known at sample ``n`` (the target of the prediction made at ``n - h``
   arrives at ``n``); pairs whose regressor is from the first second are skipped (the running
   RMS is not meaningful yet). The pairs are forgotten by ``λ = exp(-1 / (memory_s · f_s))``
   per sample, and every ``refit_every`` new pairs the correction ``Δw_a`` is re-solved as the
   mean of the ridge solutions ``(G + α · tr(G)/D · I)⁻¹ b`` over ``α`` in ``alphas``
   (scale-free, as in ``ridge``), for all streams, axes and ``α`` in one batched LAPACK call.
   On held-out train sessions the mean over a few ``α`` was more robust than any one ``α`` or
   than choosing among them by recent error, and one regression per axis was as good as one
   over the states of all axes at half the cost per sample. Until the first solve the
   correction is 0 (the network alone). Prediction of the network and its correction:
   ``ŷ_net,a[n+h] = y_a[n] + s_a[n] · (o_h,a[n] + Δw_aᵀ φ_a[n])``.
4. **Online blend with ``ridge``** (``blend_memory_s``; ``None`` stops after stage 3; the
   default ``"auto"`` blends at 10 Hz only, :data:`BLEND_MEMORY_S`). The
   linear baseline :class:`~medrob_gym.predictors.ridge.RidgePredictor` (its defaults) runs
   beside the network, a linear autoregressive path as in LSTNet's "highway" (Lai et al.,
   2018). The output is ``ŷ[n+h] = ŷ_ridge[n+h] + β[n] (ŷ_net[n+h] - ŷ_ridge[n+h])``, per
   stream: ``β[n]`` is the least-squares fit of ``ridge``'s errors ``y[m+h] - ŷ_ridge[m+h]`` to
   the differences ``ŷ_net[m+h] - ŷ_ridge[m+h]`` over the predictions whose target has arrived
   (``m + h <= n``), in mm over all axes, forgotten by ``exp(-1 / (blend_memory_s · f_s))``
   per sample and clipped to [0, 1] (the network's share; 1 before the first target). On the
   four held-out train sessions the blend took the mean ratio to ``ridge`` from 0.952 to
   0.928 at 400 ms and from 0.927 to 0.895 at 1000 ms (two seeds alike; docs/predictors.md);
   β was smallest (0.5-0.7 on average) on the session whose regular breathing ``ridge``
   predicts best.

**Horizons and sample rates.** The network's time constants are learned in samples, so the
weights belong to one sample rate; each file covers every horizon ``1..max_horizon`` samples
at that rate (one multi-horizon head, trained jointly). Shipped (package data,
``medrob_gym/predictors/weights/``): ``gru-10hz.npz`` (ExtMarker's native rate, the rate of
``medrob predict``; horizons 1-10 samples = 0.1-1 s) and ``gru-26hz.npz`` (``Tracking-v0``'s
rate; 1-26 samples = 38 ms-1 s; its 115 ms latency is 3 samples). A rate within 2 % of a
shipped one uses it; any other rate or a longer horizon raises
:class:`~medrob_gym.errors.InvalidArgumentError` that names what is shipped and how to
pre-train weights for the rate (``weights=`` then loads that file).

**Why the forward pass is hand-written in NumPy**: the predictor runs one sample at a time;
a PyTorch call costs ~100 µs of fixed overhead per sample (more than the whole step here),
and ``import medrob_gym`` must not import torch. The cell is PyTorch's GRU equations (gate
order r, z, n; tested equal to ``torch.nn.GRU``) on arrays of a few dozen floats.
"""

from __future__ import annotations

import io
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from scipy.special import expit

from medrob_gym._validation import check_int, check_positive
from medrob_gym.errors import DataError, InvalidArgumentError
from medrob_gym.io import atomic_write_bytes
from medrob_gym.predictors.base import Predictor, check_sequence
from medrob_gym.predictors.ridge import RidgePredictor, _single_thread
from medrob_gym.typing import FloatArray

__all__ = [
    "BLEND_MEMORY_S",
    "SHIPPED_WEIGHTS",
    "CausalFeatures",
    "GRUPredictor",
    "GRUWeights",
    "causal_features",
    "load_weights",
    "shipped_weights_path",
]

#: sample rate (Hz) -> file name of the shipped weights in medrob_gym/predictors/weights/
SHIPPED_WEIGHTS: dict[float, str] = {10.0: "gru-10hz.npz", 26.0: "gru-26hz.npz"}
#: a sample rate within this relative distance of a shipped one uses its weights
RATE_TOLERANCE = 0.02
#: the normalised inputs are clipped to ± this (a cough or a tracking glitch stays bounded)
FEATURE_CLIP = 10.0
#: the normalised targets (of pre-training and of the online pairs) are clipped to ± this
TARGET_CLIP = 50.0
#: the running RMS values are floored at this (mm), so a constant signal gives zero inputs
SCALE_FLOOR_MM = 1e-9
#: ``blend_memory_s="auto"``: sample rate (Hz) -> the blend's time constant (s). The blend with
#: ``ridge`` was chosen by leave-one-session-out on the train sessions at 10 Hz (docs/
#: predictors.md); at other rates (``Tracking-v1``'s 26 Hz) it was never validated, so it is off
BLEND_MEMORY_S: dict[float, float | None] = {10.0: 100.0}
#: the version of the weights file layout
FORMAT_VERSION = 1

_T = TypeVar("_T")

_ARRAYS = ("W_ih", "W_hh", "b_ih", "b_hh", "W_out", "b_out")


# ------------------------------------------------------------------------------ inputs
class CausalFeatures:
    """The normalised network inputs of a batch of signals ``(..., )``, one sample at a time.

    ``push(y)`` returns ``(x, s)``: ``x[..., 0] = Δy / s`` and ``x[..., 1] = (y - m) / r``
    (clipped to ±:data:`FEATURE_CLIP`), with ``s`` the running RMS of the increments (time
    constant ``scale_tau_s``), ``m`` the running mean of ``y`` (``mean_tau_s``) and ``r`` the
    running RMS of ``y - m`` (``scale_tau_s``). The running means are bias-corrected
    exponential averages (``Σ β^(n-i) v_i / Σ β^(n-i)``), so they are meaningful from the
    first samples on; the increment before the first sample is 0.
    """

    def __init__(
        self, shape: tuple[int, ...], sample_rate_hz: float, scale_tau_s: float, mean_tau_s: float
    ) -> None:
        self.beta_s = float(np.exp(-1.0 / (scale_tau_s * sample_rate_hz)))
        self.beta_m = float(np.exp(-1.0 / (mean_tau_s * sample_rate_hz)))
        self.inc_sq = np.zeros(shape)
        self.dev_sq = np.zeros(shape)
        self.mean = np.zeros(shape)
        self.norm_s = 0.0  # Σ β_s^(n-i) (1 - β_s): the bias correction of the β_s averages
        self.norm_m = 0.0
        self.prev: FloatArray | None = None

    def push(self, y: FloatArray) -> tuple[FloatArray, FloatArray]:
        bs, bm = self.beta_s, self.beta_m
        prev = self.prev
        first = prev is None
        inc = np.zeros_like(y) if prev is None else y - prev
        self.prev = y.copy()
        self.norm_s = bs * self.norm_s + (1.0 - bs)
        self.norm_m = bm * self.norm_m + (1.0 - bm)
        self.inc_sq *= bs
        self.inc_sq += (1.0 - bs) * inc * inc
        self.mean *= bm
        self.mean += (1.0 - bm) * y
        dev = np.zeros_like(y) if first else y - self.mean / self.norm_m  # 0 exactly, first
        self.dev_sq *= bs
        self.dev_sq += (1.0 - bs) * dev * dev
        s = np.maximum(np.sqrt(self.inc_sq / self.norm_s), SCALE_FLOOR_MM)
        r = np.maximum(np.sqrt(self.dev_sq / self.norm_s), SCALE_FLOOR_MM)
        x = np.stack([inc / s, dev / r], axis=-1)
        np.clip(x, -FEATURE_CLIP, FEATURE_CLIP, out=x)
        return x, s


def causal_features(
    Y: Any, sample_rate_hz: float, scale_tau_s: float, mean_tau_s: float
) -> tuple[FloatArray, FloatArray]:
    """:class:`CausalFeatures` over a block ``Y`` (``(T, ...)``): inputs ``(T, ..., 2)``, RMS ``(T, ...)``.

    The same code as the online path (a loop over time, vectorised over the other axes), so the
    network is pre-trained on exactly the inputs it sees online.
    """
    arr = np.asarray(Y, dtype=np.float64)
    feats = CausalFeatures(arr.shape[1:], sample_rate_hz, scale_tau_s, mean_tau_s)
    X = np.empty((*arr.shape, 2))
    S = np.empty(arr.shape)
    for n in range(arr.shape[0]):
        X[n], S[n] = feats.push(arr[n])
    return X, S


# ------------------------------------------------------------------------------ network
@dataclass(frozen=True, eq=False)
class GRUWeights:
    """A pre-trained network: one GRU layer (PyTorch layout) and a multi-horizon linear head.

    Attributes:
        W_ih: Input weights ``(3H, 2)``, gates in PyTorch's order (r, z, n).
        W_hh: Recurrent weights ``(3H, H)``.
        b_ih: Input biases ``(3H,)``.
        b_hh: Recurrent biases ``(3H,)``.
        W_out: Head weights ``(max_horizon, H)``: row ``k - 1`` predicts ``(y[n+k] - y[n]) / s[n]``.
        b_out: Head biases ``(max_horizon,)``.
        sample_rate_hz: The sample rate (Hz) the network was trained at.
        scale_tau_s: Time constant (s) of the running RMS values of the inputs.
        mean_tau_s: Time constant (s) of the running mean of the position input.
        meta: How the weights were made (pre-training config, library versions, loss).
    """

    W_ih: FloatArray
    W_hh: FloatArray
    b_ih: FloatArray
    b_hh: FloatArray
    W_out: FloatArray
    b_out: FloatArray
    sample_rate_hz: float
    scale_tau_s: float
    mean_tau_s: float
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def hidden(self) -> int:
        """``H``, the number of GRU units."""
        return int(self.W_hh.shape[1])

    @property
    def max_horizon(self) -> int:
        """The longest horizon (samples) of the head."""
        return int(self.W_out.shape[0])

    def check(self, where: str) -> GRUWeights:
        """Raise :class:`DataError` (naming ``where``) if the array shapes do not fit together."""
        H = self.W_hh.shape[1] if self.W_hh.ndim == 2 else -1
        shapes = {
            "W_ih": (3 * H, 2),
            "W_hh": (3 * H, H),
            "b_ih": (3 * H,),
            "b_hh": (3 * H,),
            "W_out": (self.W_out.shape[0], H),
            "b_out": (self.W_out.shape[0],),
        }
        for name, shape in shapes.items():
            arr = getattr(self, name)
            if arr.shape != shape or not np.all(np.isfinite(arr)):
                raise DataError(
                    f"{where}: array {name} has shape {arr.shape} (expected {shape}) or is not "
                    "finite; re-create the file with medrob_gym.predictors.gru_pretrain"
                )
        return self

    def step(self, x: FloatArray, h: FloatArray) -> FloatArray:
        """One GRU step: inputs ``x`` (``(N, 2)``), state ``h`` (``(N, H)``) -> new state.

        PyTorch's equations: ``r = σ(W_ir x + b_ir + W_hr h + b_hr)``, ``z`` likewise,
        ``n = tanh(W_in x + b_in + r ⊙ (W_hn h + b_hn))``, ``h' = (1 - z) ⊙ n + z ⊙ h``.
        """
        H = self.hidden
        gi = x @ self._W_ih_t + self.b_ih
        gh = h @ self._W_hh_t + self.b_hh
        rz = expit(gi[:, : 2 * H] + gh[:, : 2 * H])
        n = np.tanh(gi[:, 2 * H :] + rz[:, :H] * gh[:, 2 * H :])
        return np.asarray(n + rz[:, H:] * (h - n))

    def head(self, h: FloatArray, horizon: int) -> FloatArray:
        """The head's output for ``horizon`` samples, ``(N,)``, from states ``h`` (``(N, H)``)."""
        return np.asarray(h @ self.W_out[horizon - 1] + self.b_out[horizon - 1])

    @property
    def _W_ih_t(self) -> FloatArray:
        return self._transposed()[0]

    @property
    def _W_hh_t(self) -> FloatArray:
        return self._transposed()[1]

    def _transposed(self) -> tuple[FloatArray, FloatArray]:
        cached = self.__dict__.get("_t")
        if cached is None:  # contiguous transposes, made once (a frozen dataclass: via __dict__)
            cached = (np.ascontiguousarray(self.W_ih.T), np.ascontiguousarray(self.W_hh.T))
            self.__dict__["_t"] = cached
        return cached  # type: ignore[no-any-return]

    def save(self, path: str | Path) -> Path:
        """Write the weights as ``.npz`` (atomically); :func:`load_weights` reads them back."""
        head = {
            "format": FORMAT_VERSION,
            "sample_rate_hz": float(self.sample_rate_hz),
            "scale_tau_s": float(self.scale_tau_s),
            "mean_tau_s": float(self.mean_tau_s),
            "meta": self.meta,
        }
        arrays: dict[str, Any] = {k: np.asarray(getattr(self, k), np.float32) for k in _ARRAYS}
        arrays["header"] = np.array(json.dumps(head, sort_keys=True))
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        out = Path(path)
        atomic_write_bytes(out, buf.getvalue())
        return out


def _at_rate(table: Mapping[float, _T], rate_hz: float) -> _T | None:
    """The entry of ``table`` (by sample rate, Hz) whose rate is within
    :data:`RATE_TOLERANCE` of ``rate_hz``; None if there is none."""
    for shipped, value in table.items():
        if abs(rate_hz - shipped) <= RATE_TOLERANCE * shipped:
            return value
    return None


def shipped_weights_path(sample_rate_hz: float) -> Any:
    """The shipped weights file (an ``importlib.resources`` traversable) for a sample rate.

    Raises InvalidArgumentError if no shipped file is within :data:`RATE_TOLERANCE` of it.
    """
    rate = float(sample_rate_hz)
    name = _at_rate(SHIPPED_WEIGHTS, rate)
    if name is not None:
        return resources.files("medrob_gym.predictors").joinpath("weights", name)
    have = ", ".join(f"{r:g} Hz" for r in SHIPPED_WEIGHTS)
    raise InvalidArgumentError(
        f"sample_rate_hz: gru has pretrained weights for {have} (±{RATE_TOLERANCE:.0%}), not "
        f"{rate:g} Hz; resample the signal to one of these rates (medrob predict --rate-hz R; "
        "in Python medrob_gym.predictors.protocol.uniform(trace, R)), or pre-train weights for it "
        f"(python -m medrob_gym.predictors.gru_pretrain --rate-hz {rate:g} --out FILE) and pass "
        "weights=FILE (medrob predict --gru-weights FILE)"
    )


def load_weights(source: Any) -> GRUWeights:
    """Read a weights file (a path or an ``importlib.resources`` traversable) with NumPy.

    Cached per file (and its inode, modification time and size: a re-written file is re-read).
    """
    src = Path(source) if isinstance(source, str) else source
    try:
        st = src.stat() if isinstance(src, Path) else None
        stamp = None if st is None else (st.st_ino, st.st_mtime_ns, st.st_size)
    except OSError:
        stamp = None  # a missing file: _load_cached says so
    return _load_cached(src, stamp)


@lru_cache(maxsize=8)
def _load_cached(source: Any, stamp: tuple[int, int, int] | None) -> GRUWeights:
    where = str(source)
    try:
        with source.open("rb") as fh, np.load(fh, allow_pickle=False) as npz:
            data = {k: np.asarray(npz[k], dtype=np.float64) for k in _ARRAYS}
            head = json.loads(str(npz["header"]))
    except FileNotFoundError as exc:
        raise DataError(f"{where}: no such gru weights file") from exc
    except (OSError, ValueError, KeyError) as exc:
        # NumPy's text for a file that is no .npz invites loading it with allow_pickle=True
        why = "not a NumPy .npz archive" if "pickle" in str(exc) else str(exc)
        raise DataError(
            f"{where}: not a gru weights file ({why}); write one with python -m "
            "medrob_gym.predictors.gru_pretrain --out FILE"
        ) from exc
    if head.get("format") != FORMAT_VERSION:
        raise DataError(
            f"{where}: gru weights format {head.get('format')!r}, this version reads "
            f"{FORMAT_VERSION}; re-create it with medrob_gym.predictors.gru_pretrain"
        )
    for arr in data.values():
        arr.flags.writeable = False
    return GRUWeights(
        **data,
        sample_rate_hz=float(head["sample_rate_hz"]),
        scale_tau_s=float(head["scale_tau_s"]),
        mean_tau_s=float(head["mean_tau_s"]),
        meta=dict(head.get("meta", {})),
    ).check(where)


# ------------------------------------------------------------------------------ predictor
class GRUPredictor(Predictor):
    """Pre-trained GRU + online ridge on its state, blended online with ``ridge`` (see the module).

    Args:
        alphas: Scale-free ridge regularisations; the correction is the mean of their solutions
            (an ensemble over the regularisation strength, more robust than any one of them).
        taps: Past normalised increments of every axis added to the ridge regressor.
        memory_s: Time constant (s) of the forgetting of the ridge pairs.
        refit_every: New pairs between two solves.
        weights: A weights file from :mod:`~medrob_gym.predictors.gru_pretrain`; ``None``: the
            shipped weights for ``sample_rate_hz`` (see the module: 10 and 26 Hz).
        blend_memory_s: Time constant (s) of the online fit of the network's share ``β`` in the
            blend with ``ridge`` (stage 4); ``None``: no blend, the network and its online
            correction alone; ``"auto"``: :data:`BLEND_MEMORY_S` (100 s at 10 Hz, where the
            blend was validated; ``None`` at other rates, e.g. ``Tracking-v1``'s 26 Hz).
    """

    name = "gru"

    def __init__(
        self,
        horizon: int = 1,
        sample_rate_hz: float = 26.0,
        alphas: Sequence[float] = (3.0, 1.0, 0.3),
        taps: int = 5,
        memory_s: float = 100.0,
        refit_every: int = 20,
        weights: str | None = None,
        blend_memory_s: float | str | None = "auto",
    ) -> None:
        super().__init__(horizon=horizon, sample_rate_hz=sample_rate_hz)
        self.alphas = alphas
        self.taps = taps
        self.memory_s = memory_s
        self.refit_every = refit_every
        self.weights = weights
        self.blend_memory_s = blend_memory_s

    def network(self) -> GRUWeights:
        """The network these hyperparameters select (checked against the rate and horizon)."""
        if self.weights is None:
            net = load_weights(shipped_weights_path(self.sample_rate_hz))
        else:
            net = load_weights(str(self.weights))
            rate = float(self.sample_rate_hz)
            if abs(rate - net.sample_rate_hz) > RATE_TOLERANCE * net.sample_rate_hz:
                raise InvalidArgumentError(
                    f"sample_rate_hz: {rate:g} Hz, but weights {self.weights} were trained at "
                    f"{net.sample_rate_hz:g} Hz; resample the signal to {net.sample_rate_hz:g} Hz "
                    f"(medrob predict --rate-hz {net.sample_rate_hz:g}) or pre-train weights for "
                    f"{rate:g} Hz"
                )
        if self.horizon > net.max_horizon:
            raise InvalidArgumentError(
                f"horizon: gru's network at {net.sample_rate_hz:g} Hz predicts up to "
                f"{net.max_horizon} samples ({net.max_horizon / net.sample_rate_hz * 1e3:g} ms), "
                f"got {self.horizon}; use a shorter horizon or pre-train weights with a larger "
                "max_horizon"
            )
        return net

    def blend_memory(self) -> float | None:
        """The blend's time constant (s) these hyperparameters select (``None``: no blend)."""
        if self.blend_memory_s == "auto":
            return _at_rate(BLEND_MEMORY_S, float(self.sample_rate_hz))
        return None if self.blend_memory_s is None else float(self.blend_memory_s)

    def _check_params(self) -> None:
        super()._check_params()
        alphas = check_sequence(self.alphas, "alphas")
        if not alphas:
            raise InvalidArgumentError("alphas: needs at least one value, e.g. (1.0,)")
        for a in alphas:
            check_positive(a, "alphas")
        check_int(self.taps, "taps", minimum=0)
        check_positive(self.memory_s, "memory_s")
        check_int(self.refit_every, "refit_every", minimum=1)
        if isinstance(self.blend_memory_s, str):
            if self.blend_memory_s != "auto":
                raise InvalidArgumentError(
                    f"blend_memory_s: a time in s, None or 'auto', got {self.blend_memory_s!r}"
                )
        elif self.blend_memory_s is not None:
            check_positive(self.blend_memory_s, "blend_memory_s")
        if self.weights is not None and not isinstance(self.weights, str | Path):
            raise InvalidArgumentError(
                f"weights: expected a file path or None, got {self.weights!r}"
            )
        self.network()

    def _start(self, n_streams: int, n_axes: int) -> None:
        net = self.net_ = self.network()
        fs, h = float(self.sample_rate_hz), self.horizon
        S, d, H, M = n_streams, n_axes, net.hidden, int(self.taps)
        self.features_ = CausalFeatures((S, d), fs, net.scale_tau_s, net.mean_tau_s)
        self.state_ = np.zeros((S * d, H))
        # the last M normalised increments of every axis, newest first; a double-length ring
        # (each value written twice) keeps the window contiguous
        self.lags_ = np.zeros((S, 2 * M, d))
        self.lag_pos_ = M
        dim = H + d * (1 + M)  # per axis: its GRU state; the outputs and lags of every axis
        R = int(self.refit_every)
        # regressor, network output, scale and sample of the last h + 1 samples (ring buffers)
        self.ring_phi_ = np.zeros((h + 1, S, d, dim))
        self.ring_o_ = np.zeros((h + 1, S, d))
        self.ring_s_ = np.ones((h + 1, S, d))
        self.ring_y_ = np.zeros((h + 1, S, d))
        # pairs not yet folded into G_, b_ (folded at the next solve: one matrix product)
        self.pending_u_ = np.zeros((S, d, R, dim))
        self.pending_t_ = np.zeros((S, d, R, 1))
        self.n_pending_ = 0
        self.G_ = np.zeros((S, d, dim, dim))
        self.b_ = np.zeros((S, d, dim, 1))
        self.W_ = np.zeros((S, d, dim))  # the correction: mean of the ridge solutions
        self.lam_ = float(np.exp(-1.0 / (float(self.memory_s) * fs)))
        self.skip_ = int(np.ceil(fs))  # pairs with a regressor from the first second: skipped
        alphas = np.array([float(a) for a in self.alphas])
        self.ridge_ = alphas[:, None, None] * np.eye(dim) / dim  # α · I / D per lane
        self.blend_s_ = self.blend_memory()
        if self.blend_s_ is not None:  # stage 4: ridge beside the network
            self.linear_ = RidgePredictor(h, fs)
            self.linear_._begin(S, d)
            # the network's and ridge's predictions of the last h + 1 samples (mm)
            self.ring_net_ = np.zeros((h + 1, S, d))
            self.ring_lin_ = np.zeros((h + 1, S, d))
            # β = num / den: the forgotten sums of (net - ridge)·(y - ridge) and |net - ridge|²
            self.blend_num_ = np.zeros(S)
            self.blend_den_ = np.zeros(S)
            self.blend_lam_ = float(np.exp(-1.0 / (self.blend_s_ * fs)))
            self.beta_ = np.ones(S)  # the network's share, per stream

    def _solve(self) -> None:
        R, lam = self.n_pending_, self.lam_
        U, T = self.pending_u_[:, :, :R], self.pending_t_[:, :, :R]
        # G ← λ^R G + Σ_i λ^(R-1-i) u_i u_iᵀ (b likewise): R per-sample forgetting steps at once
        Uw = np.swapaxes(U * (lam ** np.arange(R - 1, -1, -1.0))[:, None], -1, -2)
        self.n_pending_ = 0
        with _single_thread():  # small systems: one BLAS thread is much faster (see ridge)
            self.G_ = lam**R * self.G_ + Uw @ U
            self.b_ = lam**R * self.b_ + Uw @ T
            trace = np.trace(self.G_, axis1=-2, axis2=-1) + 1e-12  # (S, d)
            # (G + α tr(G)/D I) w = b for every stream, axis and α in one batched LAPACK call
            A = self.G_[:, :, None] + trace[:, :, None, None, None] * self.ridge_
            b = np.broadcast_to(self.b_[:, :, None], (*A.shape[:-1], 1))
            try:
                w = np.linalg.solve(A, b)[..., 0]  # (S, d, lanes, dim)
            except np.linalg.LinAlgError:  # round-off on a degenerate signal
                return  # keep the previous correction
        ok = np.all(np.isfinite(w), axis=(2, 3))
        self.W_[ok] = w.mean(axis=2)[ok]

    def _step(self, y: FloatArray) -> FloatArray:
        net, h = self.net_, self.horizon
        S, d = y.shape
        x, s = self.features_.push(y)
        self.state_ = net.step(x.reshape(S * d, 2), self.state_)
        y_net = self._adapt(y, x, s, net.head(self.state_, h).reshape(S, d))
        if self.blend_s_ is None:
            return y_net
        return self._blend(y, y_net)

    def _blend(self, y: FloatArray, y_net: FloatArray) -> FloatArray:
        """Stage 4 at sample ``n``: ``ridge`` steps on ``y``; the output is ``ridge``'s
        prediction plus ``β`` times the network's difference from it (see the module)."""
        h, n = self.horizon, self.n_seen_
        y_lin = self.linear_._step(y)
        self.linear_.n_seen_ += 1
        k_now, k_old = n % (h + 1), (n - h) % (h + 1)
        if n >= h:  # the predictions made at n - h meet their target y[n] now
            diff = self.ring_net_[k_old] - self.ring_lin_[k_old]  # (S, d) mm
            num, den, lam = self.blend_num_, self.blend_den_, self.blend_lam_
            num *= lam
            num += (diff * (y - self.ring_lin_[k_old])).sum(axis=1)
            den *= lam
            den += (diff * diff).sum(axis=1)
            # β = num / den in [0, 1]; 1 (the network alone) until a difference has met a target
            beta = self.beta_
            beta.fill(1.0)
            np.divide(num, den, out=beta, where=den > 1e-12)
            np.minimum(np.maximum(beta, 0.0, out=beta), 1.0, out=beta)
        self.ring_net_[k_now] = y_net
        self.ring_lin_[k_now] = y_lin
        return np.asarray(y_lin + self.beta_[:, None] * (y_net - y_lin))

    def _adapt(self, y: FloatArray, x: FloatArray, s: FloatArray, o: FloatArray) -> FloatArray:
        """The online stage on the network's output ``o`` (``(S, d)``), after its step at ``y``.

        ``x``, ``s``: the step's inputs and running RMS. Returns the prediction ``(S, d)``.
        """
        h, n, H, M = self.horizon, self.n_seen_, self.net_.hidden, int(self.taps)
        S, d = y.shape
        k_now, k_old = n % (h + 1), (n - h) % (h + 1)
        if n - h >= self.skip_:  # the target of the prediction made at n - h has arrived
            target = (y - self.ring_y_[k_old]) / self.ring_s_[k_old]
            np.clip(target, -TARGET_CLIP, TARGET_CLIP, out=target)
            i = self.n_pending_
            self.pending_u_[:, :, i] = self.ring_phi_[k_old]
            self.pending_t_[:, :, i, 0] = target - self.ring_o_[k_old]
            self.n_pending_ = i + 1
            if self.n_pending_ == self.pending_u_.shape[2]:
                self._solve()
        phi = self.ring_phi_[k_now]  # written in place: (S, d, dim)
        phi[..., :H] = self.state_.reshape(S, d, H)
        phi[..., H : H + d] = o[:, None, :]
        if M:
            pos = self.lag_pos_ = (self.lag_pos_ - 1) % M
            self.lags_[:, pos] = x[..., 0]
            self.lags_[:, pos + M] = x[..., 0]
            phi[..., H + d :] = self.lags_[:, pos : pos + M].reshape(S, 1, M * d)
        self.ring_o_[k_now] = o
        self.ring_s_[k_now] = s
        self.ring_y_[k_now] = y
        return np.asarray(y + s * (o + np.einsum("sad,sad->sa", phi, self.W_)))
