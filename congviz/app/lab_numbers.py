"""The face lab's numbers panel: the residuals, curvatures, Prop. 4.2 check, focal points and
trihedron of :func:`congviz.core.lab.lab_numbers`, painted by the panel itself (no relayout per
drag frame)."""

from __future__ import annotations

from qtpy.QtCore import QRect, QSize, Qt
from qtpy.QtGui import QFont, QFontMetrics, QKeySequence, QPainter
from qtpy.QtWidgets import QAction, QApplication, QSizePolicy, QWidget

from congviz.app.inspector import format_number


def _g(x, digits=4) -> str:
    return format_number(x, digits)


def numbers_rows(n: dict, version: int) -> list[tuple[str, str]]:
    """(label, text) rows of the numbers panel."""
    r = n["residuals"]
    rows = [
        ("Eq. 6 residual (v1)", f"{r['v1']:.3e}"),
        ("Eq. 6* residual (v2)", f"{r['v2']:.3e}"),
        ("Eq. 11 residual (v3, max edge)", f"{r['v3']:.3e}"),
        ("unit length, max ||e_i|²−1|", f"{r['unit']:.2e}"),
        (f"H (Eq. 13, v{version})", _g(n["H"], 6)),
        ("K", _g(n["K"], 6)),
        ("k1, k2", f"{_g(n['k1'], 5)}, {_g(n['k2'], 5)}" + ("  (complex pair: k1 = k2 = H)" if n["complex_eigen"]
                                                            else "  (umbilic)" if n["umbilic"] else "")),
    ]
    p = n["prop42"]
    line = "barycenter" if version == 1 else "normal"
    for i in range(2):
        rows.append((f"Prop. 4.2 ({line} line) λ{i + 1}",
                     f"{_g(p['measured'][i], 6)}  vs 1/k{i + 1} = {_g(p['expected'][i], 6)}"))
    rows.append(("line", f"{n['line']} line: {n['line_kind']}" + ("" if n["line_valid"] else " (undefined)")))
    fps = n["focal_points"]
    if not fps:
        rows.append(("focal points", "none real (elliptic line)"))
    for i, fp in enumerate(fps):
        where = "at infinity" if fp["at_infinity"] else f"λ = {_g(fp['lambda'], 5)}, distance {_g(fp['distance'], 4)}"
        rows.append((f"focal point {i + 1}", where))
    rows.append(("trihedron of P_λ, max |cos|", _g(n["trihedron_cos"], 3) + f" ({n['trihedron_kind']} N_λ)"))
    rows.append(("torsal planes of barycenter line, |cos|", _g(n["barycenter_torsal_cos"], 3)))
    rows.append(("|e_i|", ", ".join(f"{x:.4f}" for x in n["e_lengths"])))
    return rows


class NumbersPanel(QWidget):
    """The numbers beside the picture, painted directly (two columns: label, bold value).

    Setting a QLabel's text re-lays out its dock and costs 25-70 ms of event-loop time per drag frame
    on software OpenGL (measured: one ``QLabel.setText`` 47 ms, a plain repaint 16 ms, nothing 0 ms);
    here new rows only repaint this widget, and the layout is asked again only when the number of
    lines changes. Ctrl+C (or the context menu) copies the rows as text."""

    def __init__(self, parent=None):
        super().__init__(parent)
        self.rows: list[tuple[str, str]] = []
        self._xs: list[int | None] = []  # where each row's value starts (None: on a line of its own)
        self.setSizePolicy(QSizePolicy.Preferred, QSizePolicy.Fixed)
        self.setContextMenuPolicy(Qt.ActionsContextMenu)
        self.setFocusPolicy(Qt.ClickFocus)
        copy = QAction("Copy the numbers", self)
        copy.setShortcut(QKeySequence.Copy)
        copy.setShortcutContext(Qt.WidgetShortcut)
        copy.triggered.connect(lambda: QApplication.clipboard().setText(self.text()))
        self.addAction(copy)
        self._bold = QFont(self.font())
        self._bold.setBold(True)

    def _row_height(self) -> int:
        return QFontMetrics(self._bold).height() + 2

    def key_width(self) -> int:
        """The label column: as wide as the widest label, at most 58 % of the panel."""
        fm = QFontMetrics(self.font())
        widest = max((fm.horizontalAdvance(k) for k, _ in self.rows), default=0) + 10
        return int(min(widest, 0.58 * max(self.width(), 200)))

    def _value_x(self) -> list[int | None]:
        """Per row, where its value starts: in the value column, else right after its own label, else
        (``None``) on a line of its own under the label."""
        kw, w = self.key_width(), max(self.width(), 200) - 8  # a margin on the right
        fm, fmb = QFontMetrics(self.font()), QFontMetrics(self._bold)
        out = []
        for k, v in self.rows:
            vw = fmb.horizontalAdvance(v)
            if vw <= w - kw and fm.horizontalAdvance(k) <= kw - 6:
                out.append(kw)
            elif fm.horizontalAdvance(k) + 12 + vw <= w:
                out.append(w - vw)
            else:
                out.append(None)
        return out

    def _n_lines(self) -> int:
        return len(self.rows) + sum(x is None for x in self._xs)

    def sizeHint(self) -> QSize:
        return QSize(360, max(1, self._n_lines()) * self._row_height() + 4)

    def minimumSizeHint(self) -> QSize:
        return self.sizeHint()

    def set_rows(self, rows) -> None:
        rows = [(str(k), str(v)) for k, v in rows]
        if rows == self.rows:
            return
        before = self._n_lines()
        self.rows = rows
        self._xs = self._value_x()
        if self._n_lines() != before:  # only then is the layout asked again
            self.updateGeometry()
        self.update()

    def resizeEvent(self, event) -> None:
        super().resizeEvent(event)
        self._xs = self._value_x()
        self.updateGeometry()

    def paintEvent(self, event) -> None:
        p = QPainter(self)
        h = self._row_height()
        w = self.width()
        fm = QFontMetrics(self.font())
        fmb = QFontMetrics(self._bold)
        y = 2
        for (k, v), vx in zip(self.rows, self._xs, strict=True):
            own_line = vx is None
            kspace = (w if own_line else vx) - 6
            p.setFont(self.font())
            p.drawText(QRect(0, y, kspace, h), int(Qt.AlignLeft | Qt.AlignVCenter),
                       fm.elidedText(k, Qt.ElideRight, kspace))
            if own_line:
                y += h
            x = 16 if own_line else vx
            p.setFont(self._bold)
            p.drawText(QRect(x, y, w - x, h), int(Qt.AlignLeft | Qt.AlignVCenter),
                       fmb.elidedText(v, Qt.ElideRight, w - x - 2))
            y += h
        p.end()

    def text(self) -> str:
        """The rows as plain text, one ``label: value`` line each."""
        return "\n".join(f"{k}: {v}" for k, v in self.rows)
