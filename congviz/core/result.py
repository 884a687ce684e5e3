"""The result of an analysis: :class:`Analysis` (frozen, read-only arrays) and its file formats
(``.npz``, ``.ply``; ``.vtp`` and ``.csv`` through :mod:`congviz.core.export`)."""

from __future__ import annotations

import json
from dataclasses import dataclass, fields, replace
from functools import cached_property
from pathlib import Path

import numpy as np

from congviz.core.atomic import atomic_write_encoded, npz_bytes
from congviz.core.curvature import FaceCurvatures, face_curvatures
from congviz.core.focal import NORMAL_TOL
from congviz.core.mesh import TriMesh
from congviz.core.normality import relative_residuals
from congviz.core.policy import NoiseEstimate, is_noisy
from congviz.core.settings import AnalysisError, AnalysisSettings, resolved_weights
from congviz.core.vertex_curvature import rings_of_patch, vertex_curvatures

#: Keys every saved ``.npz`` has (the CLI contract), besides the extra diagnostics.
NPZ_KEYS = ("vertices", "faces", "normals", "normals_initial", "H", "K", "k1", "k2", "dir1", "dir2", "beta",
            "residual")


def _finite_or_none(x) -> float | None:
    return float(x) if x is not None and np.isfinite(x) else None


def _float_or_nan(x) -> float:
    return float(x) if x is not None else float("nan")


QUANTITIES = ("H", "K", "k1", "k2", "beta", "residual", "asymmetry")


def _face_quantity(name: str, doc: str) -> property:
    """A read-only attribute of :class:`Analysis`: the face quantity ``name`` of its record."""

    def get(self) -> np.ndarray:
        return getattr(self.curvatures, name)

    get.__name__, get.__doc__ = name, doc
    return property(get, doc=doc)


@dataclass(frozen=True, eq=False, repr=False)
class Analysis:
    """One analysed mesh: the mesh, its congruence ``e_i`` and the face curvatures. Frozen: a
    result is data, like the :class:`TriMesh` it belongs to (fields cannot be set, arrays are
    read-only, ``warnings`` and ``history`` are tuples); :meth:`with_source` and
    :func:`dataclasses.replace` make changed copies.

    Read a face quantity as an attribute, ``result.H`` (``K``, ``k1``, ``k2``, ``dir1``, ``dir2``,
    ``beta``, ``residual``, ``asymmetry``), or by name with :meth:`quantity` (UIs). ``curvatures``
    is the :class:`~congviz.core.curvature.FaceCurvatures` record the core's functions take
    (line tracing, Steiner patches), not a second way to read the quantities.

    Curvatures are in the units of the file (docs/conventions.md: outward normals, sphere ``H = −1/R``);
    ``residual_c`` and ``residual_n`` are Table 1's ``c`` and ``n`` at unit average edge length.
    """

    mesh: TriMesh
    settings: AnalysisSettings
    normals_initial: np.ndarray
    normals: np.ndarray
    curvatures: FaceCurvatures
    residual_c: float
    residual_n: float
    iterations: int = 0
    seconds: float = 0.0
    converged: bool = True
    cancelled: bool = False
    flipped: np.ndarray | None = None
    #: ``(c, n)`` after each iteration
    history: tuple[tuple[float, float], ...] = ()
    warnings: tuple[str, ...] = ()
    source: str = ""
    vertices_initial: np.ndarray | None = None
    residual_c_initial: float = float("nan")
    #: μ actually used, the patch actually used, and the noise estimate (median jet-fit residual in
    #: mean edge lengths) that chose them
    regularization: float = float("nan")
    patch: str = "face"
    noise_level: float = float("nan")
    noise_ratio: float = float("nan")
    noise_correlation: float = float("nan")
    noise_scale_ratio: float = float("nan")
    #: h κ of the noise estimate (:attr:`congviz.core.policy.NoiseEstimate.curvature_scale`)
    noise_curvature_scale: float = float("nan")
    #: h ΔH of the noise estimate (:attr:`congviz.core.policy.NoiseEstimate.curvature_variation`)
    noise_curvature_variation: float = float("nan")
    #: whether the boundary normals were optimised (the setting, or freed by the noise rule)
    free_boundary: bool = False
    #: normals the optimisation ends on the turn limit with (within 1° of 89° from their initial normals, the
    #: limit holding them there: :func:`congviz.core.policy.turn_guard`)
    guarded_vertices: int = 0
    #: initial jet normals repaired before the optimisation: replaced where they lie more than 60° from the
    #: area-weighted normal (the fit crossed a gap), turned over where they point against their 1-ring
    repaired_normals: int = 0
    #: faces of non-zero area whose curvatures are not finite
    nonfinite_faces: int = 0
    #: per-face β (degrees) of the initial normals on the initial mesh
    beta_initial: np.ndarray | None = None

    def __post_init__(self):
        # a result is data, like the mesh it belongs to: its arrays are read-only, its lists tuples
        object.__setattr__(self, "history", tuple(tuple(float(x) for x in h) for h in self.history))
        object.__setattr__(self, "warnings", tuple(str(w) for w in self.warnings))
        arrays = [self.normals_initial, self.normals, self.flipped, self.vertices_initial, self.beta_initial]
        arrays += [getattr(self.curvatures, f.name) for f in fields(self.curvatures)]
        for a in arrays:
            if isinstance(a, np.ndarray):
                a.flags.writeable = False

    @property
    def noise(self) -> NoiseEstimate:
        """The noise estimate that chose μ and the patch (:mod:`congviz.core.policy`)."""
        return NoiseEstimate(self.noise_level, self.noise_ratio, self.noise_correlation, self.noise_scale_ratio,
                             self.noise_curvature_scale, self.noise_curvature_variation)

    def __repr__(self) -> str:
        m = self.mesh
        return (f"<Analysis {m.name or self.source or 'mesh'!s}: {m.n_faces} faces, {self.settings.method}, "
                f"normality v{self.settings.normality}, c = {self.residual_c:.3g}, {self.iterations} iterations>")

    def with_source(self, source: str, warnings=()) -> Analysis:
        """The same result attributed to ``source`` (a path or a label), with ``warnings`` (e.g. the
        loader's repairs) before its own: how the app and batches label a result computed from a
        mesh they loaded themselves."""
        return replace(self, source=str(source), warnings=(*warnings, *self.warnings))

    # -- the face quantities: one attribute each (F rows; dir1/dir2 F×3) --------------------
    H = _face_quantity("H", "Mean curvature per face (Eq. 13; sphere of radius R: −1/R).")
    K = _face_quantity("K", "Gaussian curvature per face (Eq. 13).")
    k1 = _face_quantity("k1", "Larger principal curvature per face (eigenvalue of the shape operator, Prop. 4.1).")
    k2 = _face_quantity("k2", "Smaller principal curvature per face.")
    dir1 = _face_quantity("dir1", "Unit principal direction of ``k1`` per face (F×3).")
    dir2 = _face_quantity("dir2", "Unit principal direction of ``k2`` per face (F×3).")
    beta = _face_quantity("beta", "Angle (degrees) between ``e_i + e_j + e_k`` and the face normal.")
    residual = _face_quantity("residual", "The face's normality residual of the chosen version (Eq. 7, 7* or 11).")
    asymmetry = _face_quantity("asymmetry", "``|Λ₁₂ − Λ₂₁| / 2`` of the shape operator (zero where Eq. 6* holds).")

    # -- curvatures at the vertices (Remark 4.3; congviz.core.vertex_curvature) -------------
    @cached_property
    def vertex(self):
        """The congruence's H, K, k1, k2, principal directions and shape operator at the vertices
        (:class:`~congviz.core.vertex_curvature.VertexQuantities`, V rows, read-only): Steiner ratios
        over each vertex's star, or its k-ring neighbourhood when the faces used ``ringN``."""
        return vertex_curvatures(self.mesh, self.normals, rings=rings_of_patch(self.patch))

    @property
    def n_flipped(self) -> int:
        return 0 if self.flipped is None else int(np.count_nonzero(self.flipped))

    @property
    def displacement(self) -> np.ndarray | None:
        """Per-vertex distance moved by the joint optimisation (file units), ``None`` for fixed vertices."""
        if self.vertices_initial is None:
            return None
        return np.linalg.norm(self.mesh.vertices - self.vertices_initial, axis=1)

    def displacement_stats(self) -> dict | None:
        """``{"max", "rms", "max_edge", "rms_edge"}``: file units and mean input edge lengths."""
        d = self.displacement
        if d is None:
            return None
        h = TriMesh(self.vertices_initial, self.mesh.faces).mean_edge_length
        mx, rms = float(d.max(initial=0.0)), float(np.sqrt(np.mean(d ** 2))) if d.size else 0.0
        return {"max": mx, "rms": rms, "max_edge": mx / h, "rms_edge": rms / h}

    @property
    def normal_turn(self) -> np.ndarray:
        """Per-vertex angle (degrees) between the initial and the optimised normals."""
        d = np.einsum("ij,ij->i", self.normals_initial, self.normals) / np.maximum(
            np.linalg.norm(self.normals_initial, axis=1) * np.linalg.norm(self.normals, axis=1), 1e-300)
        return np.degrees(np.arccos(np.clip(d, -1.0, 1.0)))

    def tradeoff(self) -> dict:
        """What the optimisation did: c, mean/max β and mean/max normal turn, before and after."""
        def finite(x):
            x = np.asarray(x, dtype=float) if x is not None else np.zeros(0)
            return x[np.isfinite(x)]

        b0, b1, t = finite(self.beta_initial), finite(self.beta), finite(self.normal_turn)
        return {
            "residual_c_initial": _finite_or_none(self.residual_c_initial), "residual_c": self.residual_c,
            "beta_mean_initial": float(b0.mean()) if b0.size else None,
            "beta_max_initial": float(b0.max()) if b0.size else None,
            "beta_mean": float(b1.mean()) if b1.size else None,
            "beta_max": float(b1.max()) if b1.size else None,
            "normal_turn_mean": float(t.mean()) if t.size else None,
            "normal_turn_max": float(t.max()) if t.size else None,
        }

    def normality_stats(self) -> dict:
        """Max and median relative normality residual per face (:func:`congviz.core.normality.relative_residuals`
        of the version) and the fraction of faces at most ``NORMAL_TOL`` (the inspector's normal faces)."""
        rel = relative_residuals(self.mesh.vertices / self.mesh.mean_edge_length, self.mesh.faces, self.normals,
                                 self.settings.normality)
        rel = rel[np.isfinite(rel)]
        if rel.size == 0:
            return {"relative_residual_max": None, "relative_residual_median": None, "faces_normal": None}
        return {"relative_residual_max": float(rel.max()), "relative_residual_median": float(np.median(rel)),
                "faces_normal": float(np.mean(rel <= NORMAL_TOL))}

    def quantity(self, name: str) -> np.ndarray:
        """A per-face quantity by name (:data:`QUANTITIES`): ``result.quantity("H") is result.H``."""
        if name not in QUANTITIES:
            raise KeyError(f"unknown quantity {name!r} (choose {', '.join(QUANTITIES)})")
        return getattr(self, name)

    def summary(self) -> dict:
        """The CLI's ``--json`` object."""

        def stats(x):
            x = x[np.isfinite(x)]
            if x.size == 0:
                return {"min": None, "max": None, "mean": None}
            return {"min": float(x.min()), "max": float(x.max()), "mean": float(x.mean())}

        b = self.beta[np.isfinite(self.beta)]
        tr = self.tradeoff()
        return {
            "mesh": self.mesh.name,
            "faces": self.mesh.n_faces,
            "vertices": self.mesh.n_vertices,
            "dof": self.mesh.degrees_of_freedom,
            "normality": self.settings.normality,
            "method": self.settings.method,
            "normals": self.settings.normals,
            "regularization": _finite_or_none(self.regularization),
            "regularization_rule": "given" if self.settings.regularization is not None else (
                "exact" if self.settings.exact_normality else "auto"),
            "exact_normality": self.settings.exact_normality,
            "patch": self.patch,
            "noise_level": None if not np.isfinite(self.noise_level) else float(self.noise_level),
            "noise_ratio": _finite_or_none(self.noise_ratio),
            "noise_correlation": _finite_or_none(self.noise_correlation),
            "noise_scale_ratio": _finite_or_none(self.noise_scale_ratio),
            "noise_curvature_scale": _finite_or_none(self.noise_curvature_scale),
            "noise_curvature_variation": _finite_or_none(self.noise_curvature_variation),
            "noise_white_level": self.noise.white_level if np.isfinite(self.noise_level) else None,
            "noisy": is_noisy(self.noise),
            "free_boundary": self.free_boundary,
            "guarded_vertices": self.guarded_vertices,
            "repaired_normals": self.repaired_normals,
            "nonfinite_faces": self.nonfinite_faces,
            "residual_c_initial": _finite_or_none(self.residual_c_initial),
            "residual_c": self.residual_c,
            "residual_n": self.residual_n,
            "iterations": self.iterations,
            "seconds": self.seconds,
            "converged": self.converged,
            "flipped_normals": self.n_flipped,
            **self.normality_stats(),
            "move_vertices": self.settings.move_vertices,
            "weights": resolved_weights(self.settings) if self.settings.move_vertices else None,
            "displacement": self.displacement_stats(),
            "beta_max": float(b.max()) if b.size else None,
            "beta_mean": float(b.mean()) if b.size else None,
            "beta_median": float(np.median(b)) if b.size else None,
            "beta_mean_initial": tr["beta_mean_initial"],
            "beta_max_initial": tr["beta_max_initial"],
            "normal_turn_mean": tr["normal_turn_mean"],
            "normal_turn_max": tr["normal_turn_max"],
            "H": stats(self.H),
            "K": stats(self.K),
            "warnings": list(self.warnings),
        }

    # -- files ------------------------------------------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        c = self.curvatures
        out = {
            "vertices": self.mesh.vertices,
            "faces": self.mesh.faces,
            "normals": self.normals,
            "normals_initial": self.normals_initial,
            "H": c.H, "K": c.K, "k1": c.k1, "k2": c.k2, "dir1": c.dir1, "dir2": c.dir2,
            "beta": c.beta, "residual": c.residual,
            "beta_initial": np.full(self.mesh.n_faces, np.nan) if self.beta_initial is None else self.beta_initial,
            "normal_turn": self.normal_turn,
            "asymmetry": c.asymmetry, "shape_operator": c.shape_operator, "frame": c.frame,
            "projection_normal": c.normal, "complex_eigen": c.complex_eigen,
            "history": np.asarray(self.history, dtype=float).reshape(-1, 2),
            "flipped": np.zeros(self.mesh.n_vertices, bool) if self.flipped is None else self.flipped,
            "settings_json": np.array(json.dumps(self.settings.to_dict())),
            "summary_json": np.array(json.dumps(self.summary())),
            "source": np.array(self.source),
        }
        if self.vertices_initial is not None:
            out["vertices_initial"] = self.vertices_initial
        return out

    def save(self, path) -> Path:
        """Write ``.npz`` (all arrays) or ``.ply`` (mesh, normals, per-face attributes) atomically."""
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in (".npz", ".ply"):
            raise AnalysisError(f"{path}: unknown output format (use .npz or .ply)")
        if path.is_dir():
            raise AnalysisError(f"{path}: is a directory")
        parent = path.parent if str(path.parent) else Path(".")
        if not parent.is_dir():
            raise AnalysisError(f"{path}: folder {parent} does not exist")
        if suffix == ".ply":  # with the vertex curvatures as vertex properties, as write_result writes it
            from congviz.core.export import ply_bytes  # late: export reads results (a cycle)

            return atomic_write_encoded(path, lambda: ply_bytes(self))
        return atomic_write_encoded(path, self.to_npz_bytes)

    def to_npz_bytes(self) -> bytes:
        """The ``.npz`` file of :meth:`save` as bytes (compressed; every array of :meth:`to_arrays`)."""
        return npz_bytes(self.to_arrays())

    def to_ply_bytes(self) -> bytes:
        """Binary little-endian PLY: vertices with optimised normals, faces with H, K, k1, k2, β, residual."""
        V, F = self.mesh.n_vertices, self.mesh.n_faces
        vdt = np.dtype([("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("nx", "<f8"), ("ny", "<f8"), ("nz", "<f8")])
        fnames = ["H", "K", "k1", "k2", "beta", "residual"]
        fdt = np.dtype([("n", "u1"), ("i", "<i4", (3,))] + [(n, "<f8") for n in fnames]
                       + [(f"dir1_{a}", "<f8") for a in "xyz"])
        va = np.empty(V, vdt)
        for k, name in enumerate("xyz"):
            va[name] = self.mesh.vertices[:, k]
            va["n" + name] = self.normals[:, k]
        fa = np.empty(F, fdt)
        fa["n"] = 3
        fa["i"] = self.mesh.faces
        for n in fnames:
            fa[n] = getattr(self, n)
        for k, a in enumerate("xyz"):
            fa[f"dir1_{a}"] = self.dir1[:, k]
        header = ["ply", "format binary_little_endian 1.0", "comment congviz " + json.dumps(self.settings.to_dict()),
                  f"element vertex {V}"] + [f"property double {n}" for n in vdt.names]
        header += [f"element face {F}", "property list uchar int vertex_indices"]
        header += [f"property double {n}" for n in fdt.names[2:]]
        header += ["end_header"]
        return ("\n".join(header) + "\n").encode("ascii") + va.tobytes() + fa.tobytes()

    def to_pyvista(self):
        """A ``pyvista.PolyData``: cell data H, K, k1, k2, beta, residual, dir1, dir2; point normals ``e_i``.

        Delegates to :func:`congviz.scene.export.analysis_to_pyvista` (PyVista is imported only here,
        the core stays VTK-free).
        """
        from congviz.scene.export import analysis_to_pyvista  # here: VTK loads only for this (the core stays VTK-free)

        return analysis_to_pyvista(self)

    def export(self, path) -> Path:
        """Write ``.npz``, ``.ply``, ``.vtp`` or ``.csv`` by suffix (:func:`congviz.core.export.write_result`)."""
        from congviz.core.export import write_result  # late: export reads results (a cycle)

        return write_result(self, path)

    @classmethod
    def load(cls, path) -> Analysis:
        """Read an ``.npz`` written by :meth:`save` (data only: never unpickles; validated before anything is
        decompressed: :func:`congviz.core.result_file.read_result_file`)."""
        from congviz.core.result_file import read_result_file  # late: it imports this module (NPZ_KEYS)
        path = Path(path)
        d, settings, summary = read_result_file(path)  # arrays, settings and summary validated (AnalysisError)
        diag = {"shape_operator": "shape_operator", "frame": "frame", "projection_normal": "normal",
                "asymmetry": "asymmetry", "complex_eigen": "complex_eigen"}
        if any(k not in d for k in diag):  # an older or trimmed file: recompute them (Eq. 13), never zeros
            try:
                own = face_curvatures(d["vertices"], d["faces"], d["normals"], settings.normality)
            except (ValueError, IndexError) as exc:
                raise AnalysisError(f"{path}: not a congviz result file ({exc})") from None
            for k, attr in diag.items():
                d.setdefault(k, getattr(own, attr))
        curv = FaceCurvatures(
            H=d["H"], K=d["K"], k1=d["k1"], k2=d["k2"], dir1=d["dir1"], dir2=d["dir2"],
            shape_operator=d["shape_operator"], frame=d["frame"], normal=d["projection_normal"],
            asymmetry=d["asymmetry"], complex_eigen=d["complex_eigen"],
            beta=d["beta"], residual=d["residual"], version=settings.normality,
        )
        mesh = TriMesh(d["vertices"], d["faces"], name=summary.get("mesh", path.stem))
        return cls(
            mesh=mesh, settings=settings, normals_initial=d["normals_initial"], normals=d["normals"],
            curvatures=curv, residual_c=float(summary.get("residual_c", np.nan)),
            residual_n=float(summary.get("residual_n", np.nan)), iterations=int(summary.get("iterations", 0)),
            seconds=float(summary.get("seconds", 0.0)), converged=bool(summary.get("converged", True)),
            flipped=d.get("flipped"), history=[tuple(h) for h in d.get("history", np.zeros((0, 2)))],
            warnings=list(summary.get("warnings", [])), source=str(d.get("source", "")),
            vertices_initial=d.get("vertices_initial"),
            residual_c_initial=_float_or_nan(summary.get("residual_c_initial")),
            regularization=_float_or_nan(summary.get("regularization")),
            patch=str(summary.get("patch", "face")),
            noise_level=_float_or_nan(summary.get("noise_level")),
            noise_ratio=_float_or_nan(summary.get("noise_ratio")),
            noise_correlation=_float_or_nan(summary.get("noise_correlation")),
            noise_scale_ratio=_float_or_nan(summary.get("noise_scale_ratio")),
            noise_curvature_scale=_float_or_nan(summary.get("noise_curvature_scale")),
            noise_curvature_variation=_float_or_nan(summary.get("noise_curvature_variation")),
            free_boundary=bool(summary.get("free_boundary", settings.free_boundary)),
            guarded_vertices=int(summary.get("guarded_vertices", 0)),
            repaired_normals=int(summary.get("repaired_normals", 0)),
            nonfinite_faces=int(summary.get("nonfinite_faces", 0)),
            beta_initial=d.get("beta_initial"),
        )
