"""Robot and scene assets of the worlds, generated at run time into a per-user cache folder.

* :mod:`~difvar.envs.assets.mesh`: STL / OBJ vertices, fitted primitives, the cache folder;
* :mod:`~difvar.envs.assets.kuka`: the low-poly Kuka iiwa (Row) and its variant with prismatic
  box fingers (Row-real), with the arm's rest pose;
* :mod:`~difvar.envs.assets.panda`: the low-poly Franka Panda (Desk), with its rest pose;
* :mod:`~difvar.envs.assets.urdf`: :class:`UrdfBuilder`, a URDF writer for scenes made of
  primitives (the Desk's desk and pill case, the Row-real objects).
"""

from __future__ import annotations

from difvar.envs.assets.kuka import (
    KUKA_COLORS,
    KUKA_FINGER_MAX_OPENING,
    KUKA_FINGER_SIZE,
    KUKA_FINGER_Z,
    KUKA_REST_POSE,
    lowpoly_kuka_gripper_urdf,
    lowpoly_kuka_urdf,
)
from difvar.envs.assets.mesh import (
    cache_dir,
    fit_cylinder,
    read_obj_vertices,
    read_stl,
    rpy_matrix,
)
from difvar.envs.assets.panda import PANDA_REST_POSE, lowpoly_panda_urdf
from difvar.envs.assets.urdf import RGBA, Joint, Link, Primitive, UrdfBuilder, Vec3

__all__ = [
    "KUKA_COLORS",
    "KUKA_FINGER_MAX_OPENING",
    "KUKA_FINGER_SIZE",
    "KUKA_FINGER_Z",
    "KUKA_REST_POSE",
    "PANDA_REST_POSE",
    "RGBA",
    "Joint",
    "Link",
    "Primitive",
    "UrdfBuilder",
    "Vec3",
    "cache_dir",
    "fit_cylinder",
    "lowpoly_kuka_gripper_urdf",
    "lowpoly_kuka_urdf",
    "lowpoly_panda_urdf",
    "read_obj_vertices",
    "read_stl",
    "rpy_matrix",
]
