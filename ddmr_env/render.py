"""Top-down rendering: reference path, trail, robot body and heading, wheels (the
faulty one marked), and a text overlay of time and gains. Drawn with Pillow (a
matplotlib dependency) at about a millisecond per frame."""

from __future__ import annotations

import math

import numpy as np
from PIL import Image, ImageDraw, ImageFont

BG = (250, 250, 247)
REF = (150, 150, 150)
TRAIL = (40, 110, 200)
BODY = (60, 60, 70)
WHEEL = (20, 20, 20)
FAULT = (220, 40, 40)
TARGET = (40, 170, 80)


class Renderer:
    def __init__(self, size: int = 512, margin_m: float = 1.0):
        self.size = size
        self.margin = margin_m
        self._font = ImageFont.load_default()
        self._fig = None
        self._bounds_key = None
        self._view = None

    def _fit(self, pts: np.ndarray):
        lo = pts.min(axis=0) - self.margin
        hi = pts.max(axis=0) + self.margin
        span = float(max(hi[0] - lo[0], hi[1] - lo[1], 1.0))
        center = (lo + hi) / 2
        scale = (self.size - 20) / span
        return center, scale

    def draw(self, env) -> np.ndarray:
        info = env._last_info
        ref = env._ref_path if env._ref_path is not None else np.zeros((1, 2))
        key = id(ref)
        if key != self._bounds_key:
            self._view = self._fit(np.vstack([ref, np.array(env._trail[:1] or [[0, 0]])]))
            self._bounds_key = key
        center, scale = self._view
        s = self.size

        def px(x, y):
            return (s / 2 + (x - center[0]) * scale, s / 2 - (y - center[1]) * scale)

        img = Image.new("RGB", (s, s), BG)
        d = ImageDraw.Draw(img)
        d.line([px(*p) for p in ref], fill=REF, width=2)
        if len(env._trail) > 1:
            d.line([px(*p) for p in env._trail], fill=TRAIL, width=2)
        x, y, th = info["pose"]
        xr, yr, _ = info["ref_pose"]
        cx, cy = px(xr, yr)
        d.ellipse([cx - 4, cy - 4, cx + 4, cy + 4], outline=TARGET, width=2)
        params = env.scenario.params
        half_l = params["L"]
        r = params["R"]
        # Draw at least ~14 px wide so the robot stays visible on large paths.
        k = max(1.0, 14.0 / (2 * half_l * scale))
        c, sn = math.cos(th), math.sin(th)

        def body(lx, ly):
            lx, ly = lx * k, ly * k
            return px(x + c * lx - sn * ly, y + sn * lx + c * ly)

        d.polygon([body(-0.2, -half_l * 0.8), body(0.25, -half_l * 0.8), body(0.25, half_l * 0.8),
                   body(-0.2, half_l * 0.8)], fill=BODY)
        d.line([body(0, 0), body(0.45, 0)], fill=TARGET, width=2)
        fault = info["fault"]
        active = fault["active"]
        kind = fault["kind"]
        for side, ly in (("R", -half_l), ("L", half_l)):
            bad = active and (
                (kind in ("kinematic_loe", "torque_loe") and fault[f"k_{side}"] < 1.0)
                or kind == "bias"
                or (kind == "stuck" and env.scenario.fault.get("stuck_wheel", "right")[0].upper() == side)
            )
            w = [body(-r, ly - 0.03), body(r, ly - 0.03), body(r, ly + 0.03), body(-r, ly + 0.03)]
            d.polygon(w, fill=FAULT if bad else WHEEL)
        kx, ky, kt = info["gains"]
        text = f"t = {info['t']:5.2f} s   K = ({kx:.2f}, {ky:.1f}, {kt:.2f})"
        if kind is not None:
            text += f"\nfault: {kind} {'ACTIVE' if active else 'pending'}"
        d.multiline_text((8, 6), text, fill=(0, 0, 0), font=self._font)
        return np.asarray(img, dtype=np.uint8)

    def show(self, frame: np.ndarray, pause: float):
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

    def close(self):
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
            self._fig = None
