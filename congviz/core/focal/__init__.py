"""Focal geometry of one face's piece of congruence (Sect. 2-4 of the paper), by concern:

- :mod:`~congviz.core.focal.eq5`: the batched maths of Eq. 5 — planes ``P_λ`` and offsets ``A^t``,
  focal points (Eq. 3), torsal directions (Eq. 1), the normal line (Prop. 3.2), the Prop. 4.2 check,
  and :class:`LineKind`, the one enum of line kinds;
- :mod:`~congviz.core.focal.trihedra`: one face's principal trihedra, apices and apex line
  (Eqs. 8-10, Prop. 3.3) and the adapted frame of Eq. 8;
- :mod:`~congviz.core.focal.orthogonal`: the orthogonal mesh of Fig. 5 (a sparse least-squares solve);
- :mod:`~congviz.core.focal.face`: :class:`FaceGeometry`, everything about one face, with a
  generated JSON ``to_dict``.

The samplers that only draw (the conic of Eq. 9, the Monge cone, the focal surface and the
regression curves of Fig. 2) are in :mod:`congviz.scene.focal_samplers`. Pure numpy/scipy: no Qt, no VTK.
"""

from congviz.core.focal.eq5 import (
    DEGENERATE,
    DOUBLE_ROOT_TOL,
    ELLIPTIC,
    HYPERBOLIC,
    INFINITY_TOL,
    KIND_NAMES,
    NORMAL_TOL,
    PARABOLIC,
    PARABOLIC_TOL,
    TRIHEDRON_TOL,
    UMBILIC_FORM_RATIO,
    UMBILIC_TOL,
    FaceParametrization,
    FocalDistanceCheck,
    FocalRoots,
    LineKind,
    NormalLine,
    TorsalDirections,
    barycenter_focal_points,
    congruence_point,
    face_parametrization,
    focal_coefficients,
    focal_distance_check,
    focal_points,
    line_direction,
    normal_line,
    offset_vertices,
    plane,
    plane_normal,
    plane_normal_coefficients,
    plane_vertices,
    quadratic_kind,
    reference_point,
    solve_focal_quadratic,
    torsal_directions,
    torsal_matrix,
    torsal_parameters,
)
from congviz.core.focal.face import FaceGeometry, FocalPoint, Ray, face_geometry, jsonable
from congviz.core.focal.orthogonal import OrthogonalMesh, orthogonal_mesh
from congviz.core.focal.trihedra import (
    AdaptedFrame,
    ApexLine,
    Trihedron,
    adapted_frame,
    apex,
    apex_line,
    apex_line_lams,
    principal_trihedron,
)

__all__ = [
    "AdaptedFrame", "ApexLine", "DEGENERATE", "DOUBLE_ROOT_TOL", "ELLIPTIC", "FaceGeometry", "FaceParametrization",
    "FocalDistanceCheck", "FocalPoint", "FocalRoots", "HYPERBOLIC", "INFINITY_TOL", "KIND_NAMES", "LineKind",
    "NORMAL_TOL", "NormalLine", "OrthogonalMesh", "PARABOLIC", "PARABOLIC_TOL", "Ray", "TRIHEDRON_TOL",
    "TorsalDirections", "Trihedron", "UMBILIC_FORM_RATIO", "UMBILIC_TOL", "adapted_frame", "apex", "apex_line",
    "apex_line_lams",
    "barycenter_focal_points", "congruence_point", "face_geometry", "face_parametrization", "focal_coefficients",
    "focal_distance_check", "focal_points", "jsonable", "line_direction", "normal_line", "offset_vertices",
    "orthogonal_mesh", "plane", "plane_normal", "plane_normal_coefficients", "plane_vertices",
    "principal_trihedron", "quadratic_kind", "reference_point", "solve_focal_quadratic", "torsal_directions",
    "torsal_matrix", "torsal_parameters",
]
