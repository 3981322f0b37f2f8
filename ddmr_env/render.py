"""Top-down rendering: reference path, trail, robot body and heading, wheels (the
faulty one marked), a text overlay of time and gains, a legend of the colours, and a
cross where the run diverged. Drawn with Pillow (a matplotlib dependency) at about a
millisecond per frame."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Callable, Dict, List, Optional, Protocol, Sequence, Tuple

import numpy as np
import numpy.typing as npt
from PIL import Image, ImageDraw, ImageFont

if TYPE_CHECKING:
    from . import _core
    from .scenario import Scenario

BG = (250, 250, 247)
REF = (150, 150, 150)
TRAIL = (40, 110, 200)
BODY = (60, 60, 70)
WHEEL = (20, 20, 20)
FAULT = (220, 40, 40)
TARGET = (40, 170, 80)
DIVERGED = (0, 0, 0)

#: The legend drawn in every frame's lower-left corner: (colour, what it shows).
LEGEND = (
    (REF, "reference path"),
    (TARGET, "reference point now / heading"),
    (TRAIL, "robot's path"),
    (FAULT, "faulty wheel (fault active)"),
)


class EpisodeSource(Protocol):
    """What [`Renderer.draw`][ddmr_env.render.Renderer.draw] reads: one episode so far.
    An [`EpisodeView`][ddmr_env.render.EpisodeView] is one; the single env draws
    through one, and ``BatchRenderer`` keeps one per env of a batch."""

    @property
    def info(self) -> Dict[str, Any]:
        """The last info dict (the env's, or ``_core.info_dict`` of a batch row)."""
        ...

    @property
    def ref_path(self) -> Optional[npt.NDArray[np.float64]]:
        """The episode's reference path, (x_r, y_r) rows (``reference_path``); None
        before the first reset."""
        ...

    @property
    def trail(self) -> Sequence[Sequence[float]]:
        """The robot's (x, y) positions so far, the reset's first."""
        ...

    @property
    def scenario(self) -> "Scenario":
        """The episode's scenario (its robot parameters and fault)."""
        ...


class BatchSource(Protocol):
    """What ``BatchRenderer`` reads of a batch (``ddmr_env._engine.BatchEngine`` is one):
    its size, the last step's info rows, the config and the core batch."""

    @property
    def n(self) -> int: ...

    @property
    def info(self) -> Optional[npt.NDArray[np.float64]]: ...

    @property
    def episode_seconds(self) -> float: ...

    @property
    def core(self) -> _core.Batch: ...

    def row_info(self, rows: Optional[npt.NDArray[np.float64]], i: int) -> Dict[str, Any]: ...


class Renderer:
    def __init__(self, size: int = 512, margin_m: float = 1.0):
        self.size = size
        self.margin = margin_m
        self._font = ImageFont.load_default()
        self._fig: Any = None
        self._im: Any = None
        self._bounds_ref: Optional[np.ndarray] = None
        self._view: Optional[Tuple[np.ndarray, float]] = None

    def _fit(self, pts: np.ndarray) -> Tuple[np.ndarray, float]:
        lo = pts.min(axis=0) - self.margin
        hi = pts.max(axis=0) + self.margin
        span = float(max(hi[0] - lo[0], hi[1] - lo[1], 1.0))
        center = (lo + hi) / 2
        scale = (self.size - 20) / span
        return center, scale

    def draw(self, episode: EpisodeSource) -> np.ndarray:
        """One frame of ``episode`` so far: anything with ``info``, ``ref_path``, ``trail``
        and ``scenario`` ([`EpisodeSource`][ddmr_env.render.EpisodeSource]), such as an
        [`EpisodeView`][ddmr_env.render.EpisodeView]. ``DDMRFaultEnv.render()`` draws
        the env's episode through one."""
        info = episode.info
        trail = episode.trail
        ref = episode.ref_path if episode.ref_path is not None else np.zeros((1, 2))
        # A new episode brings a new reference path: fit the view to it. (Holding the
        # array, not its id, so a freed path's id reused by the next cannot match.)
        if ref is not self._bounds_ref or self._view is None:
            self._view = self._fit(np.vstack([ref, np.array(list(trail[:1]) or [[0, 0]])]))
            self._bounds_ref = ref
        center, scale = self._view
        s = self.size

        def px(x: float, y: float) -> Tuple[float, float]:
            return (s / 2 + (x - center[0]) * scale, s / 2 - (y - center[1]) * scale)

        img = Image.new("RGB", (s, s), BG)
        d = ImageDraw.Draw(img)
        d.line([px(*p) for p in ref], fill=REF, width=2)
        if len(trail) > 1:
            d.line([px(*p) for p in trail], fill=TRAIL, width=2)
        x, y, th = info["pose"]
        xr, yr, _ = info["ref_pose"]
        cx, cy = px(xr, yr)
        d.ellipse([cx - 4, cy - 4, cx + 4, cy + 4], outline=TARGET, width=2)
        scenario = episode.scenario
        params = scenario.params
        half_l = params["L"]
        r = params["R"]
        # Draw at least ~14 px wide so the robot stays visible on large paths.
        k = max(1.0, 14.0 / (2 * half_l * scale))
        c, sn = math.cos(th), math.sin(th)

        def body(lx: float, ly: float) -> Tuple[float, float]:
            lx, ly = lx * k, ly * k
            return px(x + c * lx - sn * ly, y + sn * lx + c * ly)

        d.polygon(
            [body(-0.2, -half_l * 0.8), body(0.25, -half_l * 0.8), body(0.25, half_l * 0.8), body(-0.2, half_l * 0.8)],
            fill=BODY,
        )
        d.line([body(0, 0), body(0.45, 0)], fill=TARGET, width=2)
        fault = info["fault"]
        active = fault["active"]
        kind = fault["kind"]
        for touched, ly in zip(fault["wheels"], (-half_l, half_l)):
            bad = active and touched
            w = [body(-r, ly - 0.03), body(r, ly - 0.03), body(r, ly + 0.03), body(-r, ly + 0.03)]
            d.polygon(w, fill=FAULT if bad else WHEEL)
        kx, ky, kt = info["gains"]
        text = f"t = {info['t']:5.2f} s   K = ({kx:.2f}, {ky:.1f}, {kt:.2f})"
        if kind is not None:
            text += f"\nfault: {kind} {'ACTIVE' if active else 'pending'}"
        if info.get("diverged"):
            # Where the run ended: a cross on the robot, and the reason in words.
            gx, gy = px(x, y)
            for sx in (-1, 1):
                d.line([(gx - 9, gy - 9 * sx), (gx + 9, gy + 9 * sx)], fill=DIVERGED, width=3)
            text += "\nDIVERGED here (position error > divergence_bound)"
        d.multiline_text((8, 6), text, fill=(0, 0, 0), font=self._font)
        self._legend(d)
        return np.asarray(img, dtype=np.uint8)

    def _legend(self, d: "ImageDraw.ImageDraw") -> None:
        """A swatch and a name per colour of :data:`LEGEND`, lower left, on a light box."""
        row = 12
        rows = LEGEND + ((DIVERGED, "where the run diverged"),)
        h = row * len(rows) + 6
        top = self.size - h - 4
        width = 8 + 18 + max(int(d.textlength(t, font=self._font)) for _, t in rows) + 8
        d.rectangle([4, top, 4 + width, top + h], fill=(255, 255, 255), outline=(200, 200, 200))
        for k, (colour, name) in enumerate(rows):
            y = top + 4 + k * row
            if k == len(LEGEND):  # the divergence cross, as drawn on the robot
                for sx in (-1, 1):
                    d.line([(13, y + 5 - 4 * sx), (21, y + 5 + 4 * sx)], fill=colour, width=2)
            else:
                d.line([(10, y + 5), (24, y + 5)], fill=colour, width=3)
            d.text((30, y), name, fill=(0, 0, 0), font=self._font)

    def show(self, frame: np.ndarray, pause: float) -> None:
        import matplotlib.pyplot as plt

        if self._fig is None:
            plt.ion()
            self._fig, ax = plt.subplots(figsize=(5, 5))
            ax.axis("off")
            self._im = ax.imshow(frame)
        else:
            self._im.set_data(frame)
        self._fig.canvas.draw_idle()
        plt.pause(pause)

    def close(self) -> None:
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
            self._fig = None


#: Seconds between the points of the drawn reference path.
REF_PATH_STEP = 0.05


def reference_path(reference_at: Callable[[float], Tuple[float, float, float]], episode_seconds: float) -> np.ndarray:
    """(x_r, y_r) every ``REF_PATH_STEP`` s over the episode, from the episode's
    ``reference_at(t)`` (a reset ``ddmr_env._core.Sim``'s, or a batch env's)."""
    ts = np.arange(0.0, episode_seconds + 1e-9, REF_PATH_STEP)
    return np.array([reference_at(float(t))[:2] for t in ts])


class EpisodeView:
    """What [`draw`][ddmr_env.render.Renderer.draw] reads (an
    [`EpisodeSource`][ddmr_env.render.EpisodeSource]): an episode's last info, its
    reference path, the trail of positions so far (by default the info's pose alone) and
    its scenario."""

    def __init__(
        self,
        info: Dict[str, Any],
        ref_path: Optional[npt.NDArray[np.float64]],
        scenario: "Scenario",
        trail: Optional[List[Sequence[float]]] = None,
    ) -> None:
        self.info = info
        self.ref_path = ref_path
        self.trail: List[Sequence[float]] = [tuple(info["pose"][:2])] if trail is None else trail
        self.scenario = scenario


class BatchRenderer:
    """Frames of every env of a batch (a [`BatchSource`][ddmr_env.render.BatchSource]:
    ``ddmr_env._engine.BatchEngine``), as the single
    env draws them: one [`Renderer`][ddmr_env.render.Renderer] and one ``EpisodeView`` per env, a new
    view (reference path, empty trail) whenever that env resets."""

    def __init__(self, engine: BatchSource, size: int = 512) -> None:
        self._engine = engine
        self._renderers = [Renderer(size) for _ in range(engine.n)]
        self._views: List[Optional[EpisodeView]] = [None] * engine.n
        self._episode_seconds = float(engine.episode_seconds)

    def start(self, i: int) -> None:
        """Env i has just reset: a new episode view."""
        from .scenario import Scenario

        e = self._engine
        assert e.info is not None
        path = reference_path(lambda t: e.core.reference_at(i, t), self._episode_seconds)
        scenario = Scenario.from_core_dict(e.core.scenario(i))
        self._views[i] = EpisodeView(e.row_info(e.info, i), path, scenario)

    def start_all(self) -> None:
        for i in range(self._engine.n):
            self.start(i)

    def after_step(self, reset: np.ndarray) -> None:
        """Extends every trail by the step's pose; envs in ``reset`` start anew."""
        e = self._engine
        assert e.info is not None
        for i in range(e.n):
            view = self._views[i]
            if reset[i] or view is None:
                self.start(i)
            else:
                view.info = e.row_info(e.info, i)
                view.trail.append(tuple(view.info["pose"][:2]))

    def frames(self) -> List[np.ndarray]:
        """One (size, size, 3) uint8 frame per env; blank before the first reset."""
        out = []
        for r, view in zip(self._renderers, self._views):
            if view is None:
                out.append(np.full((r.size, r.size, 3), BG, np.uint8))
            else:
                out.append(r.draw(view))
        return out
