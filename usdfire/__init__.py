"""usdfire: fire simulation for USD pipelines.

Importing the package registers the codeless ``usdFire`` schema plug-in
(``usdfire/plugin``) with USD's plug-in registry, so it must be imported
before any stage is opened. DCCs and usdview find the same plug-in through
``PXR_PLUGINPATH_NAME=<site-packages>/usdfire/plugin`` (``usdfire
plugin-path`` prints it).
"""
from __future__ import annotations

from pathlib import Path

__version__ = "0.1.0"

PLUGIN_PATH = Path(__file__).resolve().parent / "plugin"


def register_schema() -> None:
    """Register the usdFire schema plug-in (idempotent). Imports ``pxr`` lazily."""
    from pxr import Plug, Usd

    Plug.Registry().RegisterPlugins([str(PLUGIN_PATH)])
    reg = Usd.SchemaRegistry()
    if not (reg.FindConcretePrimDefinition("FireSimulation")
            and reg.FindAppliedAPIPrimDefinition("FireFuelAPI")):
        raise RuntimeError(f"usdFire schema did not register from {PLUGIN_PATH}: import usdfire "
                           "before any USD stage is opened or pxr.UsdVol/UsdGeom schemas are used (the schema "
                           "registry is built once), or set PXR_PLUGINPATH_NAME to this folder")


try:  # a farm node without usd-core can still import the solvers
    import pxr  # noqa: F401
except ImportError:  # pragma: no cover
    pass
else:
    register_schema()
