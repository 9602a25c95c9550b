"""Which pixels the estimator samples (stride N), and what that costs.

The 3x3 Sobel kernel fits only on the interior, rows and columns 1 .. n-2, so a full
pass visits (n-2)^2 centres.  Stride N visits every N-th centre in each direction:
``m = ceil((n-2)/N)`` per axis, the most that fit.

The lattice is centred on the image: it starts at ``1 + floor(slack/2)`` where
``slack = (n-3) - (m-1)N`` is the room left over.  It is exactly symmetric about the
image centre whenever ``slack`` is even.  When it is odd (an even-sized image with an
even stride, e.g. 160 px at N = 2, 4, ...), no uniform lattice on the pixel grid can be
symmetric, because the centre lies half-way between pixels; the lattice is then off by
half a pixel, which moves the mean sampled x or y by 0.5 px out of ~80 px.  The
original code started at pixel 1, off by up to N/2 px.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class AxisSamples:
    """Sampled centres along one axis: indices ``start, start+step, ...`` (count of them)."""

    start: int
    step: int
    count: int

    def shifted(self, offset: int) -> slice:
        """Slice selecting the samples' neighbours at ``offset`` (-1, 0 or +1)."""
        first = self.start + offset
        return slice(first, first + (self.count - 1) * self.step + 1, self.step)

    @property
    def indices(self) -> range:
        return range(self.start, self.start + self.count * self.step, self.step)


def axis_samples(size: int, stride: int) -> AxisSamples:
    """The centred stride lattice over the interior 1 .. size-2 of one axis."""
    interior = size - 2
    count = math.ceil(interior / stride)
    slack = (interior - 1) - (count - 1) * stride
    return AxisSamples(start=1 + slack // 2, step=stride, count=count)


def stride_cost(stride: int, size: int | tuple[int, int] = 160) -> float:
    """Fraction of the full-interior work that stride N does (thesis Table 3.1).

    size: image side [px], or (height, width).  Returns sampled centres divided by
    (height-2)(width-2).  This is thesis eq. 3.5 the right way up; the thesis's printed
    table has 50 % at N = 2, where the formula gives 25 %.
    """
    if not isinstance(stride, int) or stride < 1:
        raise ValueError(f"stride must be an integer >= 1, got {stride!r}")
    height, width = (size, size) if isinstance(size, int) else size
    if height < 3 or width < 3:
        raise ValueError(f"image must be at least 3x3 pixels, got {height}x{width}")
    rows, cols = axis_samples(height, stride), axis_samples(width, stride)
    return (rows.count * cols.count) / ((height - 2) * (width - 2))
