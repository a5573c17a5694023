"""Draw the skater, board, ground and step as RGB frames (headless, with Pillow).

The camera follows the board horizontally; the reference is drawn as a faint
ghost behind the simulated skater.
"""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

from .features import BOARD
from .ground import Ground
from .model import SkaterParams

SKY = (245, 247, 250)
GROUND = (90, 90, 95)
BODY = (31, 119, 180)
BOARD_COLOUR = (140, 80, 30)
GHOST = (200, 200, 205)
TEXT = (40, 40, 40)


class SceneRenderer:
    """Frames (H, W, 3) uint8 of a body state, the reference ghost and the ground."""

    def __init__(
        self,
        params: SkaterParams,
        ground: Ground,
        size: tuple[int, int] = (480, 360),
        view_width: float = 3.0,  # m of world shown across the frame
    ):
        self.params, self.ground = params, ground
        self.width, self.height = size
        self.scale = self.width / view_width  # px per m
        self.lengths = np.array(params.body_lengths())
        self._figure = None

    def _to_px(self, points: np.ndarray, centre_x: float) -> list[tuple[float, float]]:
        pts = np.atleast_2d(points)
        x = (pts[:, 0] - centre_x) * self.scale + self.width / 2
        y = self.height - (pts[:, 1] + 0.4) * self.scale
        return list(zip(x.tolist(), y.tolist()))

    def _segments(self, pos: np.ndarray, angle: np.ndarray) -> np.ndarray:
        axis = np.stack([np.cos(angle), np.sin(angle)], axis=-1)
        half = (self.lengths / 2)[:, None] * axis
        return np.stack([pos - half, pos + half], axis=1)  # (B, 2, 2)

    def _draw_skater(self, draw, pos, angle, centre_x, body, board, width) -> None:
        segments = self._segments(pos, angle)
        for i, seg in enumerate(segments):
            colour = board if i == BOARD else body
            draw.line(self._to_px(seg, centre_x), fill=colour, width=width)
        p = self.params
        c, s = np.cos(angle[BOARD]), np.sin(angle[BOARD])
        r = max(2, int(0.03 * self.scale))
        for x in (-p.wheelbase / 2, p.wheelbase / 2):
            local = np.array([x, -p.ground_clearance + 0.03])
            centre = pos[BOARD] + [c * local[0] - s * local[1], s * local[0] + c * local[1]]
            ((u, v),) = self._to_px(centre, centre_x)
            draw.ellipse([u - r, v - r, u + r, v + r], outline=board, width=2)

    def draw(
        self,
        pos: np.ndarray,
        angle: np.ndarray,
        ghost_pos: np.ndarray | None = None,
        ghost_angle: np.ndarray | None = None,
        caption: str = "",
    ) -> np.ndarray:
        """A frame of bodies at ``pos`` (B, 2) [m], ``angle`` (B,) [rad], world frame."""
        image = Image.new("RGB", (self.width, self.height), SKY)
        draw = ImageDraw.Draw(image)
        centre_x = float(pos[BOARD, 0]) if np.all(np.isfinite(pos)) else 0.0
        before, after = self.ground.levels()
        e, far = self.ground.edge_x, 100.0
        outline = [(-far, before), (e, before), (e, after), (far, after), (far, -5), (-far, -5)]
        draw.polygon(self._to_px(np.array(outline), centre_x), fill=GROUND)
        if ghost_pos is not None and ghost_angle is not None:
            self._draw_skater(draw, ghost_pos, ghost_angle, centre_x, GHOST, GHOST, 6)
        if np.all(np.isfinite(pos)):
            self._draw_skater(draw, pos, angle, centre_x, BODY, BOARD_COLOUR, 5)
        if caption:
            draw.text((8, 8), caption, fill=TEXT)
        return np.asarray(image, dtype=np.uint8)

    def show(self, frame: np.ndarray, pause: float) -> None:
        """Show a frame in a matplotlib window (render_mode="human")."""
        import matplotlib.pyplot as plt

        if self._figure is None:
            plt.ion()
            self._figure, ax = plt.subplots()
            ax.set_axis_off()
            self._image = ax.imshow(frame)
        else:
            self._image.set_data(frame)
        self._figure.canvas.draw_idle()
        plt.pause(pause)

    def close(self) -> None:
        if self._figure is not None:
            import matplotlib.pyplot as plt

            plt.close(self._figure)
            self._figure = None
