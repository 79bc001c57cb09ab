"""Render quality presets: what MuJoCo's renderer draws besides the plain lit scene."""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class RenderQuality:
    """What the renderer draws; shadows and multisampling cost ~10x on software GL."""

    shadows: bool
    reflection: bool
    msaa_samples: int


RENDER_QUALITY = {
    # Default: no shadows, no reflections, no multisampling (~660 frames/s at 84x84 on Mesa llvmpipe).
    "fast": RenderQuality(shadows=False, reflection=False, msaa_samples=0),
    # MuJoCo's defaults, as the authors' mujoco-py renders looked (~270 frames/s).
    "paper": RenderQuality(shadows=True, reflection=True, msaa_samples=4),
}


def render_quality(name: str) -> RenderQuality:
    """Returns the preset called ``name``; raises ValueError listing the valid ones."""
    if name not in RENDER_QUALITY:
        raise ValueError(f"unknown render_quality {name!r}; expected one of {sorted(RENDER_QUALITY)}")
    return RENDER_QUALITY[name]
