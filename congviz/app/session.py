"""Session files in the app: the window's view to a session and back.

Reading, validating, writing and rendering sessions is :mod:`congviz.scene.session` (no Qt there);
this module only maps a validated session onto the window's widgets and back.
"""

from __future__ import annotations

import json

from congviz.scene.session import FORMAT, VERSION, SessionError, check_session, mesh_entry, resolve_source


# ----------------------------------------------------------------------------- window <-> session
def session_from_window(win, session_path) -> dict:
    """Everything needed to reopen ``win``'s view (validated, ready for :func:`write_session`)."""
    if win.source is None:
        raise SessionError("nothing to save: no mesh is open")
    op, ip = win.overlay_panel, win.inspector_panel
    vp = win.camera.widget()
    data = {
        "format": FORMAT, "version": VERSION,
        "mesh": mesh_entry(win.source, session_path),
        "settings": win.current_settings().to_dict(),
        "quantity": win.quantity(),
        "at": win.display_panel.colour_at(),
        **win.colours.to_session(),
        "overlays": {"edges": op.edges.isChecked(), "normals": op.normals.isChecked(),
                     "crosses": op.crosses.isChecked(), "offset": op.offset.isChecked(),
                     "t_slider": int(op.t_slider.value()), "lines": op.lines_kind(),
                     "density": int(op.density.value())},
        "inspector": {"face": win.selected_face, "lambda": float(ip.lam()),
                      "diagnostics": sorted(ip.diagnostics()), "extent": float(ip.extent.value()),
                      "see_through": ip.see_through.isChecked()},
        "compare": {"enabled": win.compare_mode, "variants": list(win.compare_variants())},
        "camera": win.camera.state(),
        "viewport_size": [int(vp.width()), int(vp.height())],
        "window_size": [int(win.width()), int(win.height())],
    }
    return check_session(json.loads(json.dumps(data)))


def apply_to_window(win, data: dict, session_path=None) -> list[str]:
    """Reopen a validated session in ``win``; returns warnings. The face, λ, user ranges and the
    camera are applied when the session's analysis is on screen (``MainWindow.defer_session``).
    Only the window's public state is used (``colours``, the panels, ``defer_session``)."""
    source, warnings = resolve_source(data, session_path)
    win.settings_panel.set_settings(data["settings"])
    win.colours.apply_session(data)
    op, ip = win.overlay_panel, win.inspector_panel
    o = data["overlays"]
    widgets = (op.edges, op.normals, op.crosses, op.offset, op.t_slider, op.lines, op.density)
    for w in widgets:
        w.blockSignals(True)
    try:
        for k in ("edges", "normals", "crosses", "offset"):
            getattr(op, k).setChecked(o[k])
        op.t_slider.setValue(o["t_slider"])
        op.set_lines_kind(o["lines"])
        op.density.setValue(o["density"])
    finally:
        for w in widgets:
            w.blockSignals(False)
    ins = data["inspector"]
    for w, set_ in ((ip.extent, lambda: ip.extent.setValue(ins["extent"])),
                    (ip.see_through, lambda: ip.see_through.setChecked(ins["see_through"]))):
        w.blockSignals(True)
        set_()
        w.blockSignals(False)
    if ins["diagnostics"] is not None:
        ip.set_diagnostics(ins["diagnostics"])
    win.set_compare_variants(data["compare"]["variants"])
    if data["window_size"] is not None and not win.isMaximized():
        win.resize(*data["window_size"])
    win.defer_session(data, source.key)
    win.display_panel.set_quantity(data["quantity"])
    win.display_panel.at_vertices.setChecked(data["at"] == "vertices")
    win.open_source(source)
    return warnings
