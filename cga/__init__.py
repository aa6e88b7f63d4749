"""cga: the conformal geometric algebra G(4,1) in numpy.

Multivectors are float64 arrays of shape ``(..., 32)`` on the blades :data:`BLADES`; they
broadcast. e1..e4 square to +1, e5 to -1, e∞ = e4 + e5 and e0 = (e5 - e4) / 2. Grade-aware
fast kernels on compact single-grade arrays are in :mod:`cga.graded`; the change to the null
basis (e1, e2, e3, e∞, e0) is in :mod:`cga.basis`.
"""

from cga import graded
from cga.algebra import BLADES, dual, gp, grade, lc, op, reverse
from cga.basis import NULL_BASIS, from_null_basis, to_null_basis
from cga.entities import (
    circle_through,
    down,
    line_through,
    plane,
    plane_params,
    plane_through,
    point_pair,
    sphere,
    sphere_params,
    sphere_through,
    up,
)
from cga.fit import fit_plane, fit_plane_groups, fit_sphere
from cga.versors import apply, rotor, translator

__all__ = [
    "BLADES",
    "NULL_BASIS",
    "apply",
    "circle_through",
    "down",
    "dual",
    "fit_plane",
    "fit_plane_groups",
    "fit_sphere",
    "from_null_basis",
    "gp",
    "grade",
    "graded",
    "lc",
    "line_through",
    "op",
    "plane",
    "plane_params",
    "plane_through",
    "point_pair",
    "reverse",
    "rotor",
    "sphere",
    "sphere_params",
    "sphere_through",
    "to_null_basis",
    "translator",
    "up",
]
