"""The shipped signal schemas (`*.schema.toml`) and the paper's specs (`*.stl`).

This folder is installed as the package `stlc.specs` (see pyproject.toml) so that
`stlc.schema.shipped_specs_dir()` finds it the same way in a checkout, an editable install and
a wheel; it holds data only.
"""
