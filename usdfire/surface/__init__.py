"""Fire fronts on triangle meshes (Beaudoin, Paquet & Poulin 2001).

Modules, one job each:

* :mod:`~usdfire.surface.topology`  adjacency, per-face geometry, barycentric fuel lookup;
* :mod:`~usdfire.surface.walk`      moving points across faces with the edge-crossing rotation;
* :mod:`~usdfire.surface.front`     the explicit front solver (normals, speeds, stamping, repair);
* :mod:`~usdfire.surface.isolines`  marching-triangles isolines of the arrival-time field;
* :mod:`~usdfire.surface.pipeline`  ``simulate(inputs, params, sink)`` over the frame range
  (``params``: :class:`usdfire.surface.params.SurfaceParams`).

The speed law is shared with the voxel solver: :mod:`usdfire.fields.speed`.
"""
