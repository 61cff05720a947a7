"""Export stage of the pictures and 3D files (``--png``, ``--glb``, ``--ply-surface``): the
sizes of the surface patch under the path and of the path's tube."""

from __future__ import annotations

import argparse

from meshmap.limits import MAX_PATCH_RESOLUTION

#: The writers these settings are for.
WRITERS = ("png", "glb", "ply_surface")


def add_args(parser: argparse.ArgumentParser) -> None:
    """``--patch-resolution``, ``--patch-margin``, ``--tube-width``."""
    group = parser.add_argument_group("pictures and 3D files (--png, --glb, --ply-surface)")
    group.add_argument("--patch-resolution", type=int, default=120, metavar="N",
                       help="grid cells of the surface patch under the path along its larger"
                            f" side (default 120, 2 to {MAX_PATCH_RESOLUTION:,}; the picture"
                            " draws at most 120)")
    group.add_argument("--patch-margin", type=float, metavar="LENGTH",
                       help="how far the patch reaches beyond the path, in flat units"
                            " (default a tenth of the path's flat extent)")
    group.add_argument("--tube-width", type=float, metavar="LENGTH",
                       help="diameter of the path's tube in --glb, in the surface's unit"
                            " (default a hundredth of the patch's diagonal)")


def options(args: argparse.Namespace) -> dict[str, object]:
    """The same :class:`~meshmap.export.layers.SceneSettings` for each of the writers."""
    from meshmap.export.layers import SceneSettings

    settings = SceneSettings(resolution=args.patch_resolution, margin=args.patch_margin,
                             tube_width=args.tube_width)
    return {name: settings for name in WRITERS}


def prepare(args: argparse.Namespace, toolpath):
    """The path as it is: pictures and 3D files only draw it."""
    return toolpath
