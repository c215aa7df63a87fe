"""``usdfire fit``: fit the look (``fire:look:*``) of a simulated stage to
target images by differentiable rendering (:mod:`render.fit_render`,
:mod:`render.optimise`), and write the fitted opinions as a layer over the stage.

Modules: :mod:`usdfire.fit.frames` (stage → one differentiable frame per
target, :mod:`render.fit_frame`), target and mask images
(:mod:`render.fit_targets`), the layer (:mod:`usdfire.stage.fit_layer`),
:mod:`usdfire.fit.report` (loss curve and triptych PNGs),
:mod:`usdfire.fit.command` (the command).
"""
