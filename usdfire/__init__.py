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
    if not Usd.SchemaRegistry.GetTypeFromSchemaTypeName("FireSimulation"):
        raise RuntimeError(f"usdFire schema did not register from {PLUGIN_PATH}: import usdfire "
                           "before any USD stage is opened (the schema registry is built once)")


try:  # a farm node without usd-core can still import the solvers
    import pxr  # noqa: F401
except ImportError:  # pragma: no cover
    pass
else:
    register_schema()
