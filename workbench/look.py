"""How the excavator is drawn in both 3D views (the workbench and the exported replay): its own
``yourdfpy`` model, its meshes matte in their URDF colours, lit by lights rather than an environment map.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh
import viser
import yourdfpy

MATTE_ROUGHNESS = 0.6
SKY_LIGHT = ((255, 255, 255), (130, 120, 105), 1.6)
"""Hemisphere light: sky colour, ground colour, intensity (beside viser's default lights)."""


def light(scene: viser.SceneApi) -> None:
    """viser's default lights without shadows and a hemisphere light, instead of the environment map.

    No shadow maps: the default light renders 3 cascaded 1024² shadow maps every frame and samples
    them per pixel, which in software WebGL (a machine without a GPU) doubled a frame's time while
    the ground's shadow was faint. No environment map: the page prefilters it before its first
    frame, which in software WebGL holds the page still for seconds.
    """
    scene.configure_default_lights(cast_shadow=False)
    scene.configure_environment_map(None)
    sky, ground, intensity = SKY_LIGHT
    scene.add_light_hemisphere("/sky_light", sky_color=sky, ground_color=ground, intensity=intensity)


def load_urdf(urdf_path: Path, links: tuple[str, ...] | None = None) -> yourdfpy.URDF:
    """A fresh ``yourdfpy`` model for drawing, its meshes painted matte (:func:`_matte`); with
    ``links``, only those links keep their visuals."""
    return _matte(_load_urdf(urdf_path, links))


def _load_urdf(urdf_path: Path, links: tuple[str, ...] | None) -> yourdfpy.URDF:
    def beside_urdf(name: str) -> str:  # mesh paths are relative to the URDF
        return str(Path(urdf_path).parent / name)

    urdf = yourdfpy.URDF.load(
        str(urdf_path), load_meshes=True, build_scene_graph=links is None, filename_handler=beside_urdf
    )
    if links is None:
        return urdf
    robot = urdf.robot
    for link in robot.links:
        if link.name not in links:
            link.visuals = []
    return yourdfpy.URDF(robot=robot, build_scene_graph=True, load_meshes=True, filename_handler=beside_urdf)


def _matte(urdf: yourdfpy.URDF) -> yourdfpy.URDF:
    """Give each single-coloured mesh a non-metallic material of its colour.

    A mesh with vertex colours only is sent as a glTF without a material, whose default is fully
    metallic: lit by lights alone it is black. The scene has lights instead of an environment map
    (:func:`light`), and painted steel is not a mirror.
    """
    for mesh in urdf.scene.geometry.values():
        visual = mesh.visual
        if visual.kind != "face" or len(visual.face_colors) == 0:
            continue
        colors = np.unique(visual.face_colors, axis=0)
        if len(colors) == 1:
            material = trimesh.visual.material.PBRMaterial(
                baseColorFactor=colors[0], metallicFactor=0.0, roughnessFactor=MATTE_ROUGHNESS
            )
            mesh.visual = trimesh.visual.TextureVisuals(material=material)
    return urdf
