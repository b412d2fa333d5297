"""MuJoCo objects of the PegInHole scene: the box with a hole and the peg."""

from __future__ import annotations

import numpy as np
from robosuite.models.objects import CompositeObject, CylinderObject
from robosuite.utils.mjcf_utils import CustomMaterial, add_to_dict

from guapo_robosuite.environments.config import PegInHoleConfig


class HoleBoxObject(CompositeObject):
    """A box with a square blind hole through its top face, built from five box geoms.

    The floor slab spans the whole footprint; four walls surround the square hole of side
    ``hole_width_m`` down to ``hole_depth_m`` below the top. Every geom has real collision geometry,
    so a peg that misses the opening by more than the clearance rests on the rim. The body frame
    is at the box centre; the hole opening is at (0, 0, box_height_m / 2) in that frame.
    """

    def __init__(self, name: str, config: PegInHoleConfig):
        self._name = name
        self.config = config
        super().__init__(**self._geom_args())
        self.append_material(
            CustomMaterial(
                texture="WoodLight",
                tex_name="box_wood",
                mat_name="box_wood_mat",
                tex_attrib={"type": "cube"},
                mat_attrib={"texrepeat": "2 2", "specular": "0.2", "shininess": "0.1"},
            )
        )

    def _geom_args(self) -> dict[str, object]:
        c = self.config
        side, height, hole, depth = c.box_size_xy_m, c.box_height_m, c.hole_width_m, c.hole_depth_m
        floor_h = height - depth
        wall_w = (side - hole) / 2.0  # width of the two walls spanning the full side
        args: dict[str, object] = {}
        # floor slab, under the hole
        add_to_dict(
            dic=args, geom_types="box", geom_locations=(0.0, 0.0, -height / 2 + floor_h / 2), geom_quats=(1, 0, 0, 0),
            geom_sizes=(side / 2, side / 2, floor_h / 2), geom_names="floor", geom_rgbas=None,
            geom_materials="box_wood_mat", geom_frictions=(1.0, 0.005, 0.0001),
        )
        z_wall = -height / 2 + floor_h + depth / 2
        walls = {
            # name: (centre x, centre y, half x, half y)
            "wall_px": ((hole + wall_w) / 2, 0.0, wall_w / 2, side / 2),
            "wall_nx": (-(hole + wall_w) / 2, 0.0, wall_w / 2, side / 2),
            "wall_py": (0.0, (hole + wall_w) / 2, hole / 2, wall_w / 2),
            "wall_ny": (0.0, -(hole + wall_w) / 2, hole / 2, wall_w / 2),
        }
        for name, (x, y, hx, hy) in walls.items():
            add_to_dict(
                dic=args, geom_types="box", geom_locations=(x, y, z_wall), geom_quats=(1, 0, 0, 0),
                geom_sizes=(hx, hy, depth / 2), geom_names=name, geom_rgbas=None, geom_materials="box_wood_mat",
                geom_frictions=(1.0, 0.005, 0.0001),
            )
        args.update(
            {
                "total_size": np.array([side / 2, side / 2, height / 2]),
                "name": self.name,
                "locations_relative_to_center": True,
                "obj_types": "all",
                "density": 500.0,
                "joints": None,
            }
        )
        return args


def make_peg(config: PegInHoleConfig) -> CylinderObject:
    """The peg: a light cylinder with no joint, welded to the hand by being appended to its body."""
    return CylinderObject(
        name="peg",
        size=[config.peg_radius_m, config.peg_length_m / 2],
        rgba=[0.85, 0.15, 0.1, 1.0],
        density=100.0,
        friction=[1.0, 0.005, 0.0001],
        joints=None,
        obj_type="all",
    )
