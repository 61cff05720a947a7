"""GLB (binary glTF 2.0): the path as a 3D scene that glTF viewers, Blender and browsers open.

Named nodes under one root node ``meshmap``:

* ``surface``: the surface around the path (:func:`meshmap.patch.surface_patch`) with its
  exact unit normals, grey, two-sided;
* ``path``: a tube of ``tube_width`` round the drawn segments (pieces apart), blue;
* ``collisions``: where the nozzle collides (``report["clearance"]``), a tube a little wider,
  red; only when there are any;
* ``waypoint 1``, ``waypoint 2``, ...: spheres of one and a half tube widths at the way
  points (projected onto the surface), orange.

Meshes keep meshmap's coordinates (the surface's length unit, z up); the root node's
transform turns them to glTF's y-up frame (x, y, z -> x, z, -y), so viewers show the part
upright. Written by trimesh's glTF exporter.
"""

from __future__ import annotations

import numpy as np

from meshmap.export.layers import (
    SceneSettings,
    collision_segments,
    oriented_faces,
    patch,
    waypoints,
)
from meshmap.export.tube import tube
from meshmap.toolpath import Toolpath

#: meshmap's z-up coordinates to glTF's y-up: the root node's transform.
Z_UP_TO_Y_UP = np.array([[1.0, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]])
#: Colours (linear RGBA) of the nodes.
COLOURS = {"surface": (0.80, 0.81, 0.85, 1.0), "path": (0.12, 0.35, 0.80, 1.0),
           "collisions": (0.85, 0.08, 0.10, 1.0), "waypoint": (1.0, 0.55, 0.0, 1.0)}
#: Vertices round the tube.
TUBE_SIDES = 12


def tube_width(toolpath: Toolpath, settings: SceneSettings, vertices: np.ndarray) -> float:
    """The tube's diameter: the setting, else a hundredth of the diagonal of the box round
    ``vertices`` (the surface patch) and the path."""
    if settings.tube_width is not None:
        return float(settings.tube_width)
    allp = np.vstack([vertices, toolpath.points])
    diagonal = float(np.linalg.norm(allp.max(axis=0) - allp.min(axis=0)))
    return 0.01 * diagonal if diagonal > 0 else 1e-3 * toolpath.surface.size


def render(toolpath: Toolpath, options: SceneSettings | None = None) -> bytes:
    """GLB bytes of the scene."""
    import trimesh

    settings = options or SceneSettings()
    mesh = patch(toolpath, settings)
    width = tube_width(toolpath, settings, mesh.vertices)
    scene = trimesh.Scene()
    scene.graph.update(frame_from=scene.graph.base_frame, frame_to="meshmap",
                       matrix=Z_UP_TO_Y_UP)

    def add(name: str, vertices, faces, colour, normals=None, two_sided=False) -> None:
        material = trimesh.visual.material.PBRMaterial(
            name=name, baseColorFactor=colour, metallicFactor=0.0, roughnessFactor=0.7,
            doubleSided=two_sided)
        geometry = trimesh.Trimesh(vertices, faces, vertex_normals=normals, process=False,
                                   visual=trimesh.visual.TextureVisuals(material=material))
        scene.add_geometry(geometry, node_name=name, geom_name=name, parent_node_name="meshmap")

    add("surface", mesh.vertices, oriented_faces(mesh), COLOURS["surface"], mesh.normals,
        two_sided=True)
    path = (toolpath.points, toolpath.normals, toolpath.tangents)
    v, f = tube(*path, 0.5 * width, drawn=toolpath.drawn, closed=toolpath.closed,
                sides=TUBE_SIDES)
    if len(f):
        add("path", v, f, COLOURS["path"])
    red = collision_segments(toolpath) & toolpath.drawn
    if np.any(red):
        v, f = tube(*path, 0.6 * width, drawn=red, sides=TUBE_SIDES)
        add("collisions", v, f, COLOURS["collisions"])
    wps = waypoints(toolpath)
    if wps:
        ball = trimesh.creation.icosphere(subdivisions=2, radius=0.75 * width)
        for i, w in enumerate(wps, 1):  # one node a way point: a handful
            add(f"waypoint {i}", ball.vertices + w.point, ball.faces, COLOURS["waypoint"],
                ball.vertex_normals)
    return scene.export(file_type="glb", include_normals=True)
