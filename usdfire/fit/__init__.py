"""``usdfire fit``: fit the look (``fire:look:*``) of a simulated stage to
target images by differentiable rendering (:mod:`usdfire.render.fit_render`,
:mod:`usdfire.render.optimise`), and write the fitted opinions as a layer over the stage.

Modules: :mod:`usdfire.fit.frames` (stage → one differentiable frame per
target, :mod:`usdfire.render.fit_frame`), target and mask images
(:mod:`usdfire.render.fit_targets`), the layer (:mod:`usdfire.stage.fit_layer`),
:mod:`usdfire.fit.report` (loss curve and triptych PNGs),
:mod:`usdfire.fit.command` (the command).
"""
