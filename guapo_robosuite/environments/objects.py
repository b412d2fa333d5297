"""MuJoCo objects of the PegInHole scene: the box with a hole and the peg."""

from __future__ import annotations

import mujoco
import numpy as np
from robosuite.models.objects import CompositeObject, CylinderObject
from robosuite.utils.mjcf_utils import CustomMaterial, add_to_dict

from guapo_robosuite.environments.config import PegInHoleConfig


class HoleBoxObject(CompositeObject):
    """A box with a square blind hole through its top face, built from five box geoms.

    The floor slab spans the whole footprint; four walls surround the square hole of side
    ``hole_width_m`` down to ``hole_depth_m`` below the top. Every geom has real collision geometry,
    so a peg that misses the opening by more than the clearance (plus the chamfer) rests on the rim.
    The body frame is at the box centre; the hole opening is at (0, 0, box_height_m / 2) in that frame.

    With c = ``chamfer_m`` > 0 the rim is bevelled at 45 degrees: the walls stop c below the top face,
    four top slabs surround an opening of side hole_width_m + 2c, and four box geoms rotated 45 degrees
    about the rim edges have their upper faces on the bevel planes, which run from the hole's side wall
    at c below the top to the top face at c outside the hole (each spans hole_width_m + 2c along its
    edge, so neighbouring bevels meet at the corners like a countersink). Every geom carries the
    sliding friction ``contact_friction``; the outer cuboid is the same with or without the chamfer.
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
        chamfer = c.chamfer_m
        friction = contact_friction_triple(c)
        floor_h = height - depth
        args: dict[str, object] = {}
        # floor slab, under the hole
        add_to_dict(
            dic=args, geom_types="box", geom_locations=(0.0, 0.0, -height / 2 + floor_h / 2), geom_quats=(1, 0, 0, 0),
            geom_sizes=(side / 2, side / 2, floor_h / 2), geom_names="floor", geom_rgbas=None,
            geom_materials="box_wood_mat", geom_frictions=friction,
        )
        # walls around the hole, from the floor up to the chamfer (to the top face without one)
        wall_h = depth - chamfer
        self._add_ring(args, "wall", hole, -height / 2 + floor_h + wall_h / 2, wall_h, friction)
        if chamfer > 0:
            # top slabs around the wider opening, then the four 45-degree bevels along the rim edges
            self._add_ring(args, "top", hole + 2 * chamfer, height / 2 - chamfer / 2, chamfer, friction)
            up = np.array([0.0, 0.0, 1.0])
            for name, outward in (("px", (1.0, 0.0)), ("nx", (-1.0, 0.0)), ("py", (0.0, 1.0)), ("ny", (0.0, -1.0))):
                e = np.array([outward[0], outward[1], 0.0])  # from the hole into this wall
                slope = (e + up) / np.sqrt(2.0)  # local x: up the bevel
                normal = (up - e) / np.sqrt(2.0)  # local z: the bevel's outward normal (into the hole, up)
                along = np.cross(normal, slope)  # local y: along the rim edge
                quat = np.zeros(4)
                mujoco.mju_mat2Quat(quat, np.column_stack([slope, along, normal]).ravel())
                thickness = chamfer  # reaches below the bevel's inner corner, inside the wall and top slab
                centre = (hole / 2 + chamfer / 2) * e + (height / 2 - chamfer / 2) * up - thickness / 2 * normal
                add_to_dict(
                    dic=args, geom_types="box", geom_locations=tuple(centre), geom_quats=tuple(quat),
                    geom_sizes=(chamfer / np.sqrt(2.0), hole / 2 + chamfer, thickness / 2), geom_names=f"chamfer_{name}",
                    geom_rgbas=None, geom_materials="box_wood_mat", geom_frictions=friction,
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

    def _add_ring(
        self, args: dict[str, object], prefix: str, opening: float, z: float, height: float,
        friction: tuple[float, float, float],
    ) -> None:
        """Four box geoms of ``height`` centred at ``z`` surrounding a square opening of side ``opening`` (metres).

        The two x walls span the box's full side; the two y walls fit between them.
        """
        side = self.config.box_size_xy_m
        wall_w = (side - opening) / 2.0
        walls = {
            # name: (centre x, centre y, half x, half y)
            f"{prefix}_px": ((opening + wall_w) / 2, 0.0, wall_w / 2, side / 2),
            f"{prefix}_nx": (-(opening + wall_w) / 2, 0.0, wall_w / 2, side / 2),
            f"{prefix}_py": (0.0, (opening + wall_w) / 2, opening / 2, wall_w / 2),
            f"{prefix}_ny": (0.0, -(opening + wall_w) / 2, opening / 2, wall_w / 2),
        }
        for name, (x, y, hx, hy) in walls.items():
            add_to_dict(
                dic=args, geom_types="box", geom_locations=(x, y, z), geom_quats=(1, 0, 0, 0),
                geom_sizes=(hx, hy, height / 2), geom_names=name, geom_rgbas=None, geom_materials="box_wood_mat",
                geom_frictions=friction,
            )


def contact_friction_triple(config: PegInHoleConfig) -> tuple[float, float, float]:
    """MuJoCo's (sliding, torsional, rolling) friction of the peg and box geoms: (contact_friction, 0.005, 0.0001)."""
    return (float(config.contact_friction), 0.005, 0.0001)


class PegObject(CylinderObject):
    """A light cylinder with no joint (welded to the hand by being appended to its body), whose collision geom has
    the contact margin ``peg_contact_margin_m`` (robosuite's cylinder fixes it at 1 mm)."""

    def __init__(self, config: PegInHoleConfig):
        self._contact_margin_m = float(config.peg_contact_margin_m)
        super().__init__(
            name="peg",
            size=[config.peg_radius_m, config.peg_length_m / 2],
            rgba=[0.85, 0.15, 0.1, 1.0],
            density=100.0,
            friction=list(contact_friction_triple(config)),
            joints=None,
            obj_type="all",
        )

    def get_collision_attrib_template(self) -> dict[str, str]:  # type: ignore[override]
        template: dict[str, str] = CylinderObject.get_collision_attrib_template()
        template["margin"] = repr(self._contact_margin_m)
        return template


def make_peg(config: PegInHoleConfig) -> CylinderObject:
    """The peg (:class:`PegObject`)."""
    return PegObject(config)
