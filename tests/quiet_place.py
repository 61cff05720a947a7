"""``place`` with its warnings silenced (flattened patterns, over-determined goals), for tests
that check the placement itself; the warnings have tests of their own."""

from __future__ import annotations

import warnings

from meshmap.placement import place


def place_quietly(*args, **kwargs):
    """:func:`meshmap.placement.place`, warnings ignored."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return place(*args, **kwargs)
