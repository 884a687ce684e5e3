"""Small QPainter widgets: the histogram of the displayed quantity (with range handles) and the
live residual plot."""

from __future__ import annotations

import math

import numpy as np
from qtpy.QtCore import QPointF, QRectF, QSize, Qt, Signal
from qtpy.QtGui import QColor, QFont, QPainter, QPainterPath, QPen
from qtpy.QtWidgets import QSizePolicy, QWidget


def cmap_colors(name: str, n: int) -> list[QColor]:
    """``n`` colours sampled from a matplotlib colour map."""
    import matplotlib  # here, not at the top: the window opens before matplotlib (~0.3 s) has loaded

    try:
        cm = matplotlib.colormaps[name]
    except KeyError:
        cm = matplotlib.colormaps["viridis"]
    rgba = cm(np.linspace(0.0, 1.0, max(n, 2)))
    return [QColor.fromRgbF(float(r), float(g), float(b)) for r, g, b, _ in rgba]


class HistogramWidget(QWidget):
    """Histogram of ``values`` over an axis that always contains the colour range ``clim``.

    Bars are painted with the colour they get on the mesh (grey outside the range). The two
    handles (vertical lines at ``clim``) can be dragged: :attr:`rangeEdited` while dragging,
    :attr:`rangeCommitted` on release. With ``symmetric`` dragging one handle mirrors the other
    about 0.
    """

    rangeEdited = Signal(float, float)
    rangeCommitted = Signal(float, float)

    BINS = 64
    MARGIN = 6

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setMinimumHeight(90)
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Fixed)
        self.setMouseTracking(True)
        self._values = np.zeros(0)
        self._source = None  # the array given to set_data (its finite values and spread are cached)
        self._spread: tuple[float, float] | None = None
        self._binned: tuple[float, float] | None = None  # the axis the counts belong to
        self._counts = np.zeros(0)
        self._edges = np.zeros(0)
        self._axis = (0.0, 1.0)
        self.clim = (0.0, 1.0)
        self.cmap = "viridis"
        self.symmetric = False
        self._drag: int | None = None
        self._colors = cmap_colors(self.cmap, 256)

    def sizeHint(self):
        return QSize(260, 100)

    # ------------------------------------------------------------------ data
    def set_data(self, values, clim, cmap: str, symmetric: bool = False) -> None:
        if values is not getattr(self, "_source", None):  # a new quantity: its finite values and spread
            v = np.asarray(values, dtype=float)
            self._source, self._values = values, v[np.isfinite(v)]
            self._spread = self._percentiles(self._values)
            self._binned = None
        if cmap != self.cmap:
            self._colors = cmap_colors(cmap, 256)
        self.cmap, self.symmetric = cmap, symmetric
        self.clim = (float(clim[0]), float(clim[1]))
        self._rebin()
        self.update()

    @staticmethod
    def _percentiles(v: np.ndarray):
        if not v.size:
            return None
        p0, p1 = np.percentile(v, [0.5, 99.5]) if v.size > 50 else (v.min(), v.max())
        return float(p0), float(p1)

    def _rebin(self) -> None:
        """The histogram's axis (the colour range widened to the 0.5-99.5 % spread of the values) and
        counts; a colour-map change or a range that gives the same axis re-uses the counts (a
        percentile and a histogram of 225k faces cost ~25 ms per change)."""
        lo, hi = self.clim
        v = self._values
        if self._spread is not None:
            lo, hi = min(lo, self._spread[0]), max(hi, self._spread[1])
        if self.symmetric:
            m = max(abs(lo), abs(hi))
            lo, hi = -m, m
        pad = 0.05 * (hi - lo) if hi > lo else 1.0
        self._axis = (lo - pad, hi + pad)
        if not (np.isfinite(self._axis).all() and np.isfinite(self._axis[1] - self._axis[0])):
            self._axis = (-1.0, 1.0)  # an unusable range never reaches np.histogram
        a, b = self._axis
        min_span = 1e-9 * max(abs(a), abs(b))  # BINS finite-sized bins must fit between a and b
        if not b - a > min_span:
            mid = 0.5 * (a + b)
            half = max(min_span, 1e-300)
            self._axis = (mid - half, mid + half)
        if self._binned == self._axis:
            return
        try:
            if not v.size:
                raise ValueError("no values")
            self._counts, self._edges = np.histogram(np.clip(v, *self._axis), bins=self.BINS, range=self._axis)
        except ValueError:  # no data, or a range numpy cannot split into BINS bins: an empty plot
            self._counts, self._edges = np.zeros(self.BINS), np.linspace(*self._axis, self.BINS + 1)
        self._binned = self._axis

    # ------------------------------------------------------------------ geometry
    def _plot_rect(self) -> QRectF:
        m = self.MARGIN
        return QRectF(m, m, self.width() - 2 * m, self.height() - 2 * m - 14)

    def _x(self, value: float) -> float:
        r = self._plot_rect()
        a, b = self._axis
        return r.left() + (value - a) / (b - a) * r.width() if b > a else r.left()

    def _value(self, x: float) -> float:
        r = self._plot_rect()
        a, b = self._axis
        return a + (x - r.left()) / max(r.width(), 1.0) * (b - a)

    # ------------------------------------------------------------------ painting
    def paintEvent(self, event):
        p = QPainter(self)
        p.setRenderHint(QPainter.RenderHint.Antialiasing)
        p.fillRect(self.rect(), self.palette().base())
        r = self._plot_rect()
        counts = self._counts
        if counts.size and counts.max() > 0:
            scale = np.log1p(counts) / np.log1p(counts.max())  # log scale: outliers stay visible
            lo, hi = self.clim
            for i, c in enumerate(scale):
                x0, x1 = self._x(self._edges[i]), self._x(self._edges[i + 1])
                mid = 0.5 * (self._edges[i] + self._edges[i + 1])
                if hi > lo and lo <= mid <= hi:
                    col = self._colors[int(round((mid - lo) / (hi - lo) * (len(self._colors) - 1)))]
                else:
                    col = QColor(170, 170, 170)
                h = c * r.height()
                p.fillRect(QRectF(x0, r.bottom() - h, max(x1 - x0 - 0.5, 0.5), h), col)
        p.setPen(QPen(QColor(90, 90, 90), 1))
        p.drawLine(QPointF(r.left(), r.bottom()), QPointF(r.right(), r.bottom()))
        a, b = self._axis
        if a < 0 < b:
            p.setPen(QPen(QColor(120, 120, 120), 1, Qt.PenStyle.DotLine))
            p.drawLine(QPointF(self._x(0.0), r.top()), QPointF(self._x(0.0), r.bottom()))
        for i, v in enumerate(self.clim):
            x = self._x(v)
            p.setPen(QPen(QColor(20, 20, 20), 2))
            p.drawLine(QPointF(x, r.top()), QPointF(x, r.bottom()))
            tri = QPainterPath()
            tri.moveTo(x, r.bottom())
            tri.lineTo(x - 5, r.bottom() + 7)
            tri.lineTo(x + 5, r.bottom() + 7)
            tri.closeSubpath()
            p.fillPath(tri, QColor(20, 20, 20) if self._drag != i else QColor(200, 60, 20))
        f = QFont(self.font())
        f.setPointSizeF(max(f.pointSizeF() - 1, 6))
        p.setFont(f)
        p.setPen(QColor(40, 40, 40))
        p.drawText(QRectF(0, r.bottom() + 6, self.width() / 2, 14),
                   Qt.AlignmentFlag.AlignLeft | Qt.AlignmentFlag.AlignVCenter, f" {self.clim[0]:.4g}")
        p.drawText(QRectF(self.width() / 2, r.bottom() + 6, self.width() / 2, 14),
                   Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter, f"{self.clim[1]:.4g} ")
        p.end()

    # ------------------------------------------------------------------ dragging
    def _handle_at(self, x: float) -> int | None:
        d = [abs(x - self._x(v)) for v in self.clim]
        i = int(np.argmin(d))
        return i if d[i] <= 8 else None

    def mousePressEvent(self, event):
        if event.button() == Qt.MouseButton.LeftButton:
            self._drag = self._handle_at(event.pos().x())
            self.update()

    def mouseMoveEvent(self, event):
        x = event.pos().x()
        if self._drag is None:
            self.setCursor(Qt.CursorShape.SizeHorCursor if self._handle_at(x) is not None
                           else Qt.CursorShape.ArrowCursor)
            return
        v = self._value(x)
        lo, hi = self.clim
        if self.symmetric:
            m = max(abs(v), 1e-300)
            lo, hi = -m, m
        elif self._drag == 0:
            lo = min(v, hi - 1e-12 * max(abs(hi), 1.0))
        else:
            hi = max(v, lo + 1e-12 * max(abs(lo), 1.0))
        self.clim = (lo, hi)
        self.update()
        self.rangeEdited.emit(lo, hi)

    def mouseReleaseEvent(self, event):
        if self._drag is not None:
            self._drag = None
            self._rebin()
            self.update()
            self.rangeCommitted.emit(*self.clim)


class ResidualPlot(QWidget):
    """Live plot of log10 c (solid) and log10 n (dashed) per iteration."""

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setMinimumHeight(110)
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Fixed)
        self.history: list[tuple[float, float]] = []
        self.max_iterations = 30

    def sizeHint(self):
        return QSize(260, 120)

    def clear(self, max_iterations: int = 30) -> None:
        self.history = []
        self.max_iterations = max(int(max_iterations), 1)
        self.update()

    def set_history(self, history, max_iterations: int | None = None) -> None:
        self.history = [(float(c), float(n)) for c, n in history]
        if max_iterations:
            self.max_iterations = max(int(max_iterations), 1)
        self.update()

    def add_point(self, c: float, n: float) -> None:
        self.history.append((float(c), float(n)))
        self.update()

    @staticmethod
    def _log(x: float) -> float:
        return math.log10(max(x, 1e-16)) if math.isfinite(x) else float("nan")

    def paintEvent(self, event):
        p = QPainter(self)
        p.setRenderHint(QPainter.RenderHint.Antialiasing)
        p.fillRect(self.rect(), self.palette().base())
        r = QRectF(34, 8, self.width() - 42, self.height() - 26)
        p.setPen(QPen(QColor(150, 150, 150), 1))
        p.drawRect(r)
        f = QFont(self.font())
        f.setPointSizeF(max(f.pointSizeF() - 1, 6))
        p.setFont(f)
        h = self.history
        n_it = max(self.max_iterations, len(h) - 1, 1)
        p.setPen(QColor(60, 60, 60))
        p.drawText(QRectF(r.left(), r.bottom() + 2, r.width(), 14), Qt.AlignmentFlag.AlignCenter, "iteration")
        if not h:
            p.drawText(r, Qt.AlignmentFlag.AlignCenter, "residual per iteration")
            p.end()
            return
        cs = [self._log(c) for c, _ in h]
        ns = [self._log(n) for _, n in h]
        vals = [v for v in cs + ns if math.isfinite(v)]
        lo, hi = (min(vals), max(vals)) if vals else (-16.0, 0.0)
        lo, hi = math.floor(lo), math.ceil(hi)
        if hi <= lo:
            hi = lo + 1

        def pt(i, v):
            return QPointF(r.left() + i / n_it * r.width(), r.bottom() - (v - lo) / (hi - lo) * r.height())

        right = Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter
        p.drawText(QRectF(0, r.top() - 6, 32, 14), right, f"1e{hi}")
        p.drawText(QRectF(0, r.bottom() - 8, 32, 14), right, f"1e{lo}")
        for series, color, style in ((cs, QColor(30, 90, 200), Qt.PenStyle.SolidLine),
                                     (ns, QColor(200, 90, 30), Qt.PenStyle.DashLine)):
            p.setPen(QPen(color, 2, style))
            path = QPainterPath()
            started = False
            for i, v in enumerate(series):
                if not math.isfinite(v):
                    continue
                if started:
                    path.lineTo(pt(i, v))
                else:
                    path.moveTo(pt(i, v))
                    started = True
            p.drawPath(path)
        c, n = h[-1]
        p.setPen(QColor(30, 90, 200))
        p.drawText(QRectF(r.left() + 4, r.top() + 2, r.width() - 8, 14), Qt.AlignmentFlag.AlignRight, f"c = {c:.3e}")
        p.setPen(QColor(200, 90, 30))
        p.drawText(QRectF(r.left() + 4, r.top() + 16, r.width() - 8, 14), Qt.AlignmentFlag.AlignRight, f"n = {n:.3e}")
        p.end()
