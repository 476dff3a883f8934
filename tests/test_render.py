"""``render_mode="rgb_array"`` of every environment: a frame that shows the task, drawn
without touching the user's matplotlib backend, and without changing the simulation."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import gymnasium as gym
import matplotlib
import numpy as np
import pytest

import medrob_gym

ENV_IDS = list(medrob_gym.ENV_IDS)

#: (steps before the first frame, steps between the two frames): far enough apart for the
#: task to have moved (Teleop: a 2 s reach at 200 Hz; PIDTuning: one more trial)
STEPS = {
    "MedRob/Tracking-v0": (30, 60),
    "MedRob/Tracking-v1": (30, 60),
    "MedRob/Correlation-v0": (30, 60),
    "MedRob/Teleop-v0": (10, 400),
    "MedRob/Teleop-v1": (10, 400),
    "MedRob/PIDTuning-v0": (1, 1),
}


@pytest.fixture
def known_backend() -> Iterator[str]:
    """A backend the envs must not replace (PIDTuning called matplotlib.use("Agg"))."""
    before = matplotlib.get_backend()
    matplotlib.use("pdf")
    yield "pdf"
    matplotlib.use(before)


def _actions(env: gym.Env[Any, Any]) -> Iterator[np.ndarray]:
    rng = np.random.default_rng(0)
    while True:  # PIDTuning: gains around the stable centre, the others: mild commands
        yield rng.uniform(-0.3, 0.3, env.action_space.shape).astype(np.float32)


def _two_frames(env_id: str, seed: int) -> tuple[gym.Env[Any, Any], np.ndarray, np.ndarray]:
    """A rendering env and its frames after ``STEPS[env_id]``: after the first steps, and
    after the steps between."""
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=seed)
    actions = _actions(env)
    frames = []
    for n in STEPS[env_id]:
        for _ in range(n):
            env.step(next(actions))
        frames.append(_frame(env))
    return env, frames[0], frames[1]


def _frame(env: gym.Env[Any, Any]) -> np.ndarray:
    frame = env.render()
    assert isinstance(frame, np.ndarray) and frame.dtype == np.uint8
    assert frame.ndim == 3 and frame.shape[2] == 3 and min(frame.shape[:2]) >= 100
    return frame


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_frames_show_the_task_and_leave_the_backend_alone(env_id: str, known_backend: str) -> None:
    """Bugs caught: a blank or one-colour frame (a black MuJoCo scene without floor and
    light), a frame that does not follow the episode (the same picture after many steps), a
    renderer that switches the user's matplotlib backend (``matplotlib.use``) or uses pyplot.
    """
    env, a, b = _two_frames(env_id, seed=0)
    for frame in (a, b):
        colours = np.unique(frame.reshape(-1, 3), axis=0)
        assert len(colours) >= 100, len(colours)  # curves, text, shading: not a blank canvas
        assert frame.std() > 15.0
    assert np.mean(np.abs(a.astype(int) - b.astype(int))) > 0.05  # the picture moved on
    assert matplotlib.get_backend() == known_backend
    env.close()


def test_teleop_frame_shows_the_intended_position_marker() -> None:
    """The green intended-position cross is visible (the old 4 mm marker hid inside the red
    tip), and the background is lit (the old scene was black around the arm)."""
    env = gym.make("MedRob/Teleop-v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.zeros(2, np.float32))
    frame = _frame(env).astype(int)
    r, g, b = frame[..., 0], frame[..., 1], frame[..., 2]
    green = (g > r + 80) & (g > b + 40)
    assert green.sum() > 50, green.sum()
    assert frame[:40].mean() > 40  # the sky above the arm is not black
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_rendering_does_not_change_the_episode(env_id: str) -> None:
    """Rendering every step gives the same episode as never rendering (Teleop's render moves
    a mocap marker and recomputes the kinematics; that must not reach the physics)."""
    drawn = gym.make(env_id, render_mode="rgb_array")
    plain = gym.make(env_id)
    assert np.array_equal(drawn.reset(seed=3)[0], plain.reset(seed=3)[0])
    actions = _actions(plain)
    for _ in range(12 if env_id != "MedRob/PIDTuning-v0" else 3):
        drawn.render()
        act = next(actions)
        o1, r1, *_ = drawn.step(act)
        o2, r2, *_ = plain.step(act)
        assert np.array_equal(o1, o2) and r1 == r2


PLOT_IDS = [i for i in ENV_IDS if "Teleop" not in i]


@pytest.mark.parametrize("env_id", PLOT_IDS)
def test_a_plot_frame_does_not_depend_on_the_frames_drawn_before(env_id: str) -> None:
    """The plot envs keep one figure and redraw it; each frame must equal the frame a fresh
    figure draws of the same state, and survive pickling.

    Bugs caught: limits not recomputed from the new data (a stale window: ``relim`` missing),
    a title or marker set left from the previous frame, a figure that cannot be pickled (an
    env that rendered could no longer be copied or sent to a subprocess).
    """
    import copy
    import pickle

    reused, old, frame = _two_frames(env_id, seed=1)
    assert np.mean(np.abs(frame.astype(int) - old.astype(int))) > 0.05  # the picture moved on
    fresh = copy.deepcopy(reused)  # the copy's figure is rebuilt at its first frame
    assert fresh.unwrapped._figure._canvas is None
    np.testing.assert_array_equal(fresh.render(), frame)
    clone = pickle.loads(pickle.dumps(reused))
    np.testing.assert_array_equal(clone.render(), frame)
    for env in (reused, clone):  # a new episode on both: the clone keeps drawing alike
        env.reset(seed=5)
        env.step(np.full(env.action_space.shape, 0.2, np.float32))
    np.testing.assert_array_equal(clone.render(), reused.render())


def test_series_figure_rebuilds_when_the_labels_change() -> None:
    """A frame with other series names draws their legend, as a fresh figure does (bug: the
    artists of the first label set reused, the data zipped onto the wrong lines)."""
    from medrob_gym.envs._tracking_render import SeriesFigure

    t = np.arange(50) / 10.0
    fig = SeriesFigure()
    fig.draw(t, {"a": np.sin(t), "b": np.cos(t)}, title="one")
    later = {"c": 2 * np.sin(t)}
    marks = {"dots": (t[::10], np.ones(5))}
    again = fig.draw(t, later, title="two", markers=marks)
    np.testing.assert_array_equal(again, SeriesFigure().draw(t, later, title="two", markers=marks))
    with_a = SeriesFigure().draw(t, {"a": 2 * np.sin(t)}, title="two", markers=marks)
    assert np.abs(again.astype(int) - with_a.astype(int)).sum() > 0  # the legend text differs


def test_series_figure_limits_and_title_follow_each_frame() -> None:
    """Bugs caught: limits kept from an earlier frame (``relim``/``autoscale_view`` missing:
    the new curve off-screen), the title not updated (the frame shows the old time and RMSE).
    """
    from medrob_gym.envs._tracking_render import SeriesFigure

    fig = SeriesFigure()
    t = np.arange(100) / 10.0
    fig.draw(t, {"y": np.sin(t)}, title="first")
    later_t = 50.0 + t
    a = fig.draw(later_t, {"y": 100.0 + 10.0 * t}, title="t=50.0 s")
    x0, x1 = fig._ax.get_xlim()
    y0, y1 = fig._ax.get_ylim()
    assert 49.0 <= x0 <= 50.0 and 59.9 <= x1 <= 61.0, (x0, x1)  # matplotlib's 5 % margins
    assert 90.0 <= y0 <= 100.0 and 199.0 <= y1 <= 210.0, (y0, y1)
    b = fig.draw(later_t, {"y": 100.0 + 10.0 * t}, title="t=51.0 s")
    changed = np.any(a != b, axis=2)
    rows = np.flatnonzero(changed.any(axis=1))
    assert rows.size and rows.max() < 30  # only the title (top 28 px) changed


@pytest.mark.parametrize("env_id", PLOT_IDS)
def test_close_frees_the_figure_and_a_later_frame_is_the_same(env_id: str) -> None:
    """``close()`` releases the render figure, as gymnasium asks of rendering resources (bug
    caught: a figure kept alive per closed env); rendering again rebuilds it, same picture."""
    env, _, frame = _two_frames(env_id, seed=2)
    assert env.unwrapped._figure is not None
    env.close()
    assert env.unwrapped._figure is None
    np.testing.assert_array_equal(env.render(), frame)
