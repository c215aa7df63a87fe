"""The layer ``usdfire fit`` writes: over the input, only the fitted
``fire:look:*`` opinions on the FireSimulation prim (through the wedge-layer
writer: relative sublayer, the input's stage metadata, atomic rename), read
back through :func:`usdfire.stage.look.read_look` so an out-of-range value is
an error, not a silent file."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from pxr import Gf, Usd, Vt

from usdfire import tokens as T
from usdfire.stage.look import read_look
from usdfire.stage.wedge_layer import write_wedge_layer


def fit_values(params, intensity: float, colors, exposure: float, thresholds=None) -> dict:
    """The fitted attributes named in ``params`` as USD values."""
    v = {}
    if T.LOOK_LAYER_THRESHOLDS in params:
        v[T.LOOK_LAYER_THRESHOLDS] = Vt.FloatArray([float(t) for t in np.asarray(thresholds)])
    if T.LOOK_INTENSITY in params:
        v[T.LOOK_INTENSITY] = float(intensity)
    if T.LOOK_LAYER_COLORS in params:
        v[T.LOOK_LAYER_COLORS] = Vt.Vec3fArray([Gf.Vec3f(*map(float, c)) for c in np.asarray(colors)])
    if T.LOOK_EXPOSURE in params:
        v[T.LOOK_EXPOSURE] = float(exposure)
    return v


def write_fit_layer(stage_path: str | Path, out: str | Path, sim_path: str, params, intensity: float,
                    colors, exposure: float, documentation: str, thresholds=None) -> Path:
    """Write the fitted layer atomically and check the composed look; returns its path.
    ``thresholds`` innermost first, as :class:`usdfire.model.Look` holds them."""
    dst = write_wedge_layer(stage_path, out, sim_path,
                            fit_values(params, intensity, colors, exposure, thresholds),
                            documentation=documentation)
    composed = Usd.Stage.Open(str(dst))
    read_look(composed.GetPrimAtPath(sim_path))        # ValueError naming prim and attribute
    return dst
