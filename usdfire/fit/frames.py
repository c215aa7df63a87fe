"""Stage → the fixed data of one fitted frame (:class:`usdfire.render.fit_frame.FitFrame`).

The stage is read through :mod:`usdfire.stage.render_read` into plain records;
everything after that is the renderer's, which never sees ``pxr``.
"""
from __future__ import annotations


def fit_frame(stage, time: float, resolution: tuple[int, int], camera: str | None = None,
              integrator_props: dict | None = None):
    """Read frame ``time`` of ``stage`` seen by ``camera`` (None: the first camera)
    at ``resolution`` (width, height) and set up its differentiable march."""
    from usdfire.render.fit_frame import fit_frame_from
    from usdfire.stage.render_read import read_frame, read_volumes

    return fit_frame_from(read_frame(stage, float(time), camera), read_volumes(stage, float(time)),
                          resolution, camera, integrator_props)
