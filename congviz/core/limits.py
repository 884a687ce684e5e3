"""Sizes congviz agrees to produce: images as large as a screen or a print needs, no larger.

An 8K screen is 7680×4320 (33 Mpx); an A3 print at 300 dpi is 4961×3508 (17 Mpx). Larger
requests (a session asking for 16384², a compare grid of 4096² views) cost gigabytes and minutes
for no visible gain, and are refused with one line.
"""

from __future__ import annotations

#: The longest side of an image (the CLI's ``--size``, a session's viewport, a compare grid).
MAX_IMAGE_SIDE = 8192
#: The most pixels of one image (an 8K screen fits, with room).
MAX_IMAGE_PIXELS = 40_000_000
#: The shortest side.
MIN_IMAGE_SIDE = 16


def image_size_problem(width: int, height: int) -> str | None:
    """Why an image of ``width × height`` is refused (one line), or ``None``."""
    if not (MIN_IMAGE_SIDE <= width <= MAX_IMAGE_SIDE and MIN_IMAGE_SIDE <= height <= MAX_IMAGE_SIDE):
        return (f"width and height must be between {MIN_IMAGE_SIDE} and {MAX_IMAGE_SIDE}, "
                f"got {width}x{height}")
    if width * height > MAX_IMAGE_PIXELS:
        return (f"{width}x{height} is {width * height / 1e6:.0f} Mpx, more than a screen or a print needs "
                f"(at most {MAX_IMAGE_PIXELS / 1e6:.0f} Mpx)")
    return None
