"""Point clouds to surfaces (``meshmap fit``). Installed as ``meshmap.fitting``.

Not built yet: see the fitting issue. Nothing here pretends to fit.
"""
