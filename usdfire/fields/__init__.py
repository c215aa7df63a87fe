"""The shared floor below the solvers: what more than one solver needs.

Arrays in, arrays out; nothing here imports a solver package (``surface``,
``flames``, ``fluid``, ``voxel``), ``usdfire.stage``, ``pxr`` or ``mitsuba``.
Modules, one job each:

* :mod:`~usdfire.fields.wind`        wind basis fields V_i (uniform, vortex, radial,
  turbulence = curl noise, field = trilinear VDB grid), the user wind Σ b_i V_i
  and the flame wind with buoyancy (fronts, flames, voxel fire);
* :mod:`~usdfire.fields.speed`       the spread-speed law s = s0·F·exp(wind + slope)
  (surface fronts and voxel fronts);
* :mod:`~usdfire.fields.distance`    signed distance to a density isosurface: shell
  volume + fast marching, local updates (voxel fire, flame collider);
* :mod:`~usdfire.fields.triangulate` fan triangulation of USD polygons (stage reader,
  validation, renderer);
* :mod:`~usdfire.fields.voxelize`    watertight mesh -> fractional occupancy grid
  (mesh fuels burnt as volumes, flame collider).
"""
