"""Chaser2d with Multi-Texture: Chaser2d in front of one of four checkerboard backgrounds (paper §4.4)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from flowrl.envs._base import StepOutcome
from flowrl.envs.chaser2d import Chaser2dEnv

# The authors' colour pairs; 255 * value truncated to uint8, as their texture modder does.
_FIRST_COLOURS = np.array([[0.48841119, 0.61174386, 0.76590786], [0.51841799, 0.2968005, 0.18772123],
                           [0.08074127, 0.7384403, 0.44130922], [0.15830987, 0.87993703, 0.27408646]])
_SECOND_COLOURS = np.array([[0.28468588, 0.25358821, 0.32756395], [0.1441643, 0.16561286, 0.96393053],
                            [0.96022672, 0.18841466, 0.02430656], [0.20455555, 0.69984361, 0.77951459]])


def checkerboard(height: int, width: int, odd_rgb: np.ndarray, even_rgb: np.ndarray) -> np.ndarray:
    """Returns a one-texel checkerboard: texel (i, j) is ``odd_rgb`` where i + j is odd, else ``even_rgb``."""
    odd = (np.add.outer(np.arange(height), np.arange(width)) % 2 == 1)[..., None]
    return np.where(odd, odd_rgb, even_rgb).astype(np.uint8)


class Chaser2dMultiTextureEnv(Chaser2dEnv):
    """Chaser2d whose sky (the background under the top-down camera) is re-painted every episode.

    The background ``k`` of each instance is drawn from that instance's seeded generator (the authors'
    modder used an unseeded one, docs/fidelity.md ENV7, which cannot be replicated meaningfully). Each background
    is a one-texel checkerboard of colour pair ``k`` over the whole 84x504 skybox bitmap (``_background_key``,
    ``_paint_background``). All instances share one model, so MuJoCo's renderer swaps the bitmap on the GPU
    only when the next instance it draws needs a different one; the raster renderer (the default) keeps each
    background's static image instead.

    Args:
        background_every: ``-1`` (the authors' registered value) re-paints at every reset; ``F > 0``
            re-paints before every step whose running step count (across episodes, starting at 1) is a
            multiple of ``F``, and not at reset.
        **kwargs: see :class:`Chaser2dEnv`.
    """

    XML: ClassVar[str] = "chaser2d_multitexture.xml"
    BACKGROUNDS: ClassVar[np.ndarray] = np.stack([
        (_FIRST_COLOURS * 255).astype(np.uint8), (_SECOND_COLOURS * 255).astype(np.uint8)], axis=1)
    """uint8 ``[4, 2, 3]``: (odd-texel colour, even-texel colour) of each background."""

    def __init__(self, background_every: int = -1, **kwargs):
        if background_every != -1 and background_every < 1:
            raise ValueError(f"background_every must be -1 (every reset) or >= 1, got {background_every}")
        self.background_every = background_every
        super().__init__(**kwargs)
        self._skybox = self.model.texture("skybox").id
        height, width = self.model.tex_height[self._skybox], self.model.tex_width[self._skybox]
        self._bitmaps = [checkerboard(height, width, odd, even) for odd, even in self.BACKGROUNDS]
        self._total_steps = np.ones(self.num_envs, dtype=np.int64)

    def _set_seed(self, seed: int | None) -> None:
        super()._set_seed(seed)
        # With background_every > 0 the authors' construction-time step (running count 0) paints the first
        # episode's background; a child generator draws it, so the task's own draws stay those of Chaser2d.
        self.background = np.zeros(self.num_envs, dtype=np.int64)
        if self.background_every > 0:
            self.background[:] = [rng.spawn(1)[0].integers(len(self.BACKGROUNDS)) for rng in self.rngs]

    def _repaint(self, i: int) -> None:
        self.background[i] = self.rngs[i].integers(len(self.BACKGROUNDS))

    def _initialize_episode(self, i: int) -> None:
        super()._initialize_episode(i)
        if self.background_every == -1:
            self._repaint(i)

    def _advance(self, i: int, action: np.ndarray) -> StepOutcome:
        if self.background_every > 0:  # the running count matters only here
            if self._total_steps[i] % self.background_every == 0:
                self._repaint(i)
            self._total_steps[i] += 1
        return super()._advance(i, action)

    def _background_key(self, i: int) -> int:
        return int(self.background[i])

    def _paint_background(self, model, key: int) -> None:
        """Writes background ``key``'s bitmap into ``model``'s skybox texture (CPU side; the renderer uploads it)."""
        adr, size = model.tex_adr[self._skybox], self._bitmaps[key].size
        model.tex_data[adr:adr + size] = self._bitmaps[key].reshape(-1)
