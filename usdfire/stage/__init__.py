"""USD I/O: the only package that imports pxr (authoring, validation, reading, writing, OpenVDB)."""
