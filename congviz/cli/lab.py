"""CLI command ``congviz lab``: the face lab window, or an off-screen render of a lab state."""

from __future__ import annotations

from congviz.cli._common import CliError, check_out, float_or_error, parse_size, quiet_vtk


def cmd_lab(args) -> int:
    from congviz.core.lab import LabState, LabStateError, check_lambda, check_seed, load_state

    size = parse_size(args.size)
    try:
        lam = None if args.lam is None else check_lambda(args.lam)
        seed = check_seed(args.seed)
    except ValueError as exc:
        raise CliError(f"--{'lambda' if 'lambda' in str(exc) else 'seed'}: {exc}") from None
    try:
        if args.state:
            state = load_state(args.state)
        else:
            state = LabState.from_preset(args.preset, seed=seed)
    except LabStateError as exc:
        raise CliError(str(exc)) from None
    if lam is not None:
        state.lam = lam
    if args.out:
        out = check_out(args.out, (".png",))
        from congviz.core.atomic import OutputError
        from congviz.scene.lab import render_state

        quiet_vtk()
        try:
            render_state(state, out, size=size)
        except OutputError as exc:
            raise CliError(str(exc)) from None
        print(f"wrote {out}")
        return 0
    try:
        from congviz.app.lab import run_lab
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise CliError(f"the desktop app is not available: {exc}") from None
    return run_lab(state, screenshot=args.screenshot, size=size)


#: The command's name and its line in ``congviz --help`` (also when only its name is registered).
NAME = "lab"
HELP = "the face lab: one face's congruence geometry under your hand (Sect. 2-3)"


def register(sub) -> None:
    from congviz.core.lab import PRESET_NAMES

    p = sub.add_parser(NAME, help=HELP,
                       description="Open the face lab (drag the tips b_i = a_i + e_i and watch P_λ, focal points, "
                                   "torsal planes, the focal surface, principal trihedra and the Monge cone), or "
                                   "render a saved lab state off-screen with --out.")
    p.add_argument("--preset", choices=PRESET_NAMES, default="generic", help="start from this face (default generic)")
    p.add_argument("--seed", type=int, default=0, help="seed of the 'random' preset")
    p.add_argument("--state", metavar="FILE.json", help="a saved lab state (File ▸ Save state)")
    p.add_argument("--lambda", dest="lam", type=float_or_error, default=None, help="λ of the plane P_λ")
    p.add_argument("--out", metavar="FILE.png", help="render off-screen to this PNG and exit (no window)")
    p.add_argument("--size", default="1400x900", metavar="WxH", help="image or window size (default 1400x900)")
    p.add_argument("--screenshot", metavar="FILE.png", help="open the window, save a screenshot of it, quit")
    p.set_defaults(func=cmd_lab)

