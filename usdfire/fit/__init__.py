"""``usdfire fit``: fit the look (``fire:look:*``) of a simulated stage to
target images by differentiable rendering (:mod:`render.fit_render`,
:mod:`render.optimise`), and write the fitted opinions as a layer over the stage.

Modules: :mod:`usdfire.fit.frames` (stage → one differentiable frame per
target), :mod:`usdfire.fit.targets` (target and mask images),
:mod:`usdfire.fit.report` (loss curve and triptych PNGs),
:mod:`usdfire.fit.command` (the command).
"""
