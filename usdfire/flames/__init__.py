"""Flames as primitives (Beaudoin et al. 2001): wind fields, skeletons, planting.

Modules, one job each:

* wind basis fields V_i and ``flame_wind`` with buoyancy live on the shared
  floor, :mod:`usdfire.fields.wind` (the voxel solver uses them too);
* :mod:`~usdfire.flames.planting`  flame roots on the burning region (Poisson in
  space-time, thinned by fuel density) and candle roots on ignition seeds;
* :mod:`~usdfire.flames.lifecycle` clamped-quadratic length, ±20% variation, detachment;
* :mod:`~usdfire.flames.skeleton`  numpy reference skeletons, widths, detached drift;
* :mod:`~usdfire.flames.kernels`   the fused Dr.Jit skeleton + wind kernel;
* :mod:`~usdfire.flames.params`    ``FlamesParams``, the solver's frozen parameters;
* :mod:`~usdfire.flames.pipeline`  ``simulate(inputs, params, sink, surface_results) -> FlamesResult``.
"""
