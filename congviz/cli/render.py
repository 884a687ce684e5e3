"""``congviz render``: an off-screen PNG of an analysis, drawn by the app's scene code.

    congviz render assets/torus.obj --show H --lines principal --out torus_H.png
    congviz render result.npz --show beta --camera xy --size 800x600 --out beta.png

``MESH`` is a mesh file (analysed with the same options as ``congviz analyze``) or an ``.npz``
written by ``congviz analyze --out``. Rendering uses :func:`congviz.scene.render.render_analysis`
(no window, no X server needed).
"""

from __future__ import annotations

from pathlib import Path

from congviz.cli._common import (
    OVERLAY_LINE_KINDS,
    UP_AXES,
    CliError,
    add_analysis_options,
    check_out,
    float_or_error,
    parse_size,
    quiet_vtk,
    run_analysis,
    warn,
)
from congviz.core.export import AT_CHOICES
from congviz.core.export import FACE_SCALARS as SHOW
from congviz.scene.up import UP_RULE, up_axis_for

#: ``--show`` quantities with vertex values (``--at vertices``; ``congviz.scene.mesh.VERTEX_QUANTITIES``)
VERTEX_SHOW = ("H", "K", "k1", "k2")

#: ``--camera`` presets (:func:`congviz.scene.mesh.set_camera` takes these names)
CAMERA_PRESETS = ("iso", "xy", "xz", "yz", "-xy", "-xz", "-yz")
DEFAULT_SIZE = (1200, 900)


def parse_camera(text: str | None):
    """A preset (``iso``, ``xy``, ``xz``, ``yz``, optionally ``-xy``...) or ``"x,y,z;fx,fy,fz;ux,uy,uz"``.

    The second form is a pyvista camera position: eye, focal point, view-up. Returns what
    :func:`congviz.scene.mesh.set_camera` takes.
    """
    if text is None:
        return None
    t = text.strip()
    if t.lower() in CAMERA_PRESETS:
        return t.lower()
    parts = t.split(";")
    if len(parts) != 3:
        raise CliError(f"--camera: expected one of {', '.join(CAMERA_PRESETS[:4])} or "
                       f"'x,y,z;fx,fy,fz;ux,uy,uz', got {text!r}")
    vecs = []
    for p in parts:
        try:
            v = tuple(float(c) for c in p.split(","))
        except ValueError:
            raise CliError(f"--camera: not a number in {p.strip()!r}") from None
        if len(v) != 3 or not all(abs(c) < float("inf") for c in v):
            raise CliError(f"--camera: each of eye, focal point and view-up needs 3 finite numbers, got {p.strip()!r}")
        vecs.append(v)
    eye, focus, up = vecs
    if eye == focus:
        raise CliError("--camera: the eye and the focal point coincide")
    if up == (0.0, 0.0, 0.0):
        raise CliError("--camera: the view-up vector is zero")
    return [eye, focus, up]


def _check_drawable(mesh, label) -> None:
    from congviz.core.scale import drawing_problem

    problem = drawing_problem(mesh)
    if problem:
        raise CliError(f"{label}: {problem}")


def _load(args):
    """An :class:`~congviz.core.analysis.Analysis` from a result ``.npz`` or by analysing a mesh
    (a mesh the renderer cannot draw is refused before it is analysed)."""
    p = Path(args.mesh)
    if p.suffix.lower() == ".npz":
        from congviz.core.analysis import Analysis

        result = Analysis.load(p)
        _check_drawable(result.mesh, args.mesh)
        return result
    return run_analysis(args, check_mesh=lambda mesh: _check_drawable(mesh, args.mesh))


def _render_session(args, out) -> int:
    from congviz.scene.session import SessionError, render_session

    size = parse_size(args.size) if args.size else None
    try:
        warnings = render_session(args.session, out, size=size)
    except SessionError as exc:
        raise CliError(str(exc)) from None
    warn(warnings or [])
    if not args.quiet:
        print(f"wrote {out} (session {args.session})")
    return 0


def cmd_render(args) -> int:
    out = check_out(args.out, (".png",))
    quiet_vtk()
    if args.session:
        if args.mesh:
            raise CliError("give either MESH or --session, not both")
        return _render_session(args, out)
    if not args.mesh:
        raise CliError("give a MESH (or --session FILE)")
    size = parse_size(args.size or f"{DEFAULT_SIZE[0]}x{DEFAULT_SIZE[1]}")
    camera = parse_camera(args.camera)
    if args.at == "vertices" and args.show not in VERTEX_SHOW:
        raise CliError(f"--show {args.show} has no vertex values (at vertices: {', '.join(VERTEX_SHOW)})")
    clim = None
    if args.range is not None:
        lo, hi = args.range
        if not (lo < hi):
            raise CliError(f"--range: LO must be below HI, got {lo:g} {hi:g}")
        clim = (lo, hi)
    result = _load(args)

    import pyvista as pv

    pv.OFF_SCREEN = True
    from congviz import progress
    from congviz.scene.mesh import SceneOptions
    from congviz.scene.render import render_analysis

    # a result file shows its mesh the way the mesh file would be shown
    up = args.up or up_axis_for(result.source if Path(args.mesh).suffix.lower() == ".npz" else args.mesh)[0]

    options = SceneOptions(show=args.show, edges=args.edges, colorbar=not args.no_colorbar, at=args.at)
    try:
        with progress.for_args(args, label=Path(args.mesh).name) as rep:
            rep.status(f"tracing {args.lines} lines and rendering" if args.lines else "rendering")
            render_analysis(result, show=args.show, out=out, size=size, clim=clim, camera=camera, lines=args.lines,
                            options=options, axes=not args.no_axes, up=up)
    except (AttributeError, ValueError) as exc:  # e.g. an unknown camera preset reaching pyvista
        raise CliError(f"render: {exc}") from None
    if not args.quiet:
        extra = f", {args.lines} lines" if args.lines else ""
        at = " at vertices" if args.at == "vertices" else ""
        print(f"wrote {out} ({size[0]}x{size[1]}, {args.show}{at} by {result.settings.method}{extra})")
    return 0


#: The command's name and its line in ``congviz --help`` (also when only its name is registered).
NAME = "render"
HELP = "render a quantity (and traced lines) to a PNG, off-screen"


def register(subparsers) -> None:
    p = subparsers.add_parser(
        NAME, help=HELP,
        description="Analyse a mesh (or load an analyze --out .npz) and render one face quantity with the app's "
                    "scene code to a PNG, without opening a window.",
    )
    add_analysis_options(p, mesh_optional=True)
    p.add_argument("--session", metavar="FILE.json", help="re-render a session saved by the app (instead of MESH)")
    p.add_argument("--show", choices=SHOW, default="H", help="face quantity to colour by (default H)")
    p.add_argument("--at", choices=AT_CHOICES, default="faces",
                   help="colour per face (default) or per vertex, interpolated across the faces (smooth; the "
                        "curvatures at the vertices, Remark 4.3)")
    p.add_argument("--lines", choices=OVERLAY_LINE_KINDS, help="overlay evenly spaced traced lines")
    p.add_argument("--range", nargs=2, type=float_or_error, metavar=("LO", "HI"),
                   help="colour range (default: robust, symmetric about 0 for signed quantities)")
    p.add_argument("--camera", metavar="VIEW",
                   help="iso (default), xy, xz, yz (prefix - for the opposite side) or 'x,y,z;fx,fy,fz;ux,uy,uz'")
    p.add_argument("--size", default=None, metavar="WxH",
                   help="image size in pixels (default 1200x900, or the session's viewport size)")
    p.add_argument("--up", choices=UP_AXES, default=None,
                   help=f"axis pointing up in the isometric view (default: from the file: {UP_RULE})")
    p.add_argument("--edges", action="store_true", help="draw the mesh edges")
    p.add_argument("--no-colorbar", action="store_true", help="no colour bar")
    p.add_argument("--no-axes", action="store_true", help="no orientation axes")
    p.add_argument("--quiet", action="store_true", help="print nothing on success, no progress on stderr")
    p.add_argument("--out", required=True, metavar="FILE.png", help="output PNG")
    p.set_defaults(func=cmd_render)


__all__ = ["SHOW", "cmd_render", "parse_camera", "parse_size", "register"]
