"""Domain decomposition by recursive coordinate bisection (host side, NumPy only).

Recursive coordinate bisection (RCB; Berger & Bokhari, IEEE Trans. Computers 36 (1987) 570):
the particles are cut by a plane normal to the longest side of their bounding box so that the
two sides hold particle counts in the ratio of the process counts given to them (⌊P/2⌋ and
⌈P/2⌉), and each side is cut again until every process has one box. The boxes are axis-aligned
and tile all space (the outer ones reach to infinity), so every point has exactly one owner:
process p owns the points x with `low[p] <= x < high[p]` on every axis.

`Decomposition` is a pure value (a (P, 6) table of boxes), the same on every process when
computed from the same points; parallel/distributed.py moves the particles to their owners and exchanges
the halos, and asks `imbalance` when to cut again.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Decomposition:
    """Boxes of P processes: boxes[p] = (low x, low y, low z, high x, high y, high z)."""

    boxes: np.ndarray

    @property
    def processes(self) -> int:
        return len(self.boxes)

    def owner(self, points) -> np.ndarray:
        """Process owning each point (N, 3) -> (N,) int."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        result = np.full(len(points), -1, dtype=np.int64)
        for p, box in enumerate(self.boxes):
            inside = np.all((points >= box[:3]) & (points < box[3:]), axis=1)
            result[inside & (result < 0)] = p
        if np.any(result < 0):  # only a NaN coordinate can be outside every box
            raise ValueError("a point with a non-finite coordinate has no owner")
        return result

    def neighbours(self, process: int, width: float) -> list:
        """Processes whose box lies within `width` of the box of `process` (not itself): those
        that can need halo copies of its particles."""
        own = self.boxes[process]
        result = []
        for q, box in enumerate(self.boxes):
            if q == process:
                continue
            gap = np.maximum(0.0, np.maximum(box[:3] - own[3:], own[:3] - box[3:]))
            if float(np.sqrt(np.sum(gap * gap))) < width:
                result.append(q)
        return result


def bisect(points, processes: int) -> Decomposition:
    """RCB of `points` (N, 3) into `processes` boxes (every process gets at least one point
    when N >= processes)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if processes < 1:
        raise ValueError("at least one process")
    boxes = np.empty((processes, 6))
    whole = np.array([-np.inf] * 3 + [np.inf] * 3)
    _bisect(points, 0, processes, whole, boxes)
    return Decomposition(boxes)


def _bisect(points, first: int, count: int, box, boxes):
    if count == 1:
        boxes[first] = box
        return
    left = count // 2
    if len(points) == 0:
        axis, cut = 0, 0.5 * (max(box[0], -1e300) + min(box[3], 1e300))
    else:
        extent = points.max(axis=0) - points.min(axis=0)
        axis = int(np.argmax(extent))
        values = np.sort(points[:, axis])
        k = int(round(len(values) * left / count))
        k = min(max(k, 1), len(values) - 1) if len(values) > 1 else 0
        if len(values) == 1:
            cut = values[0]
        else:
            # between the k-th smallest and the next: on a lattice, between two planes
            cut = 0.5 * (values[k - 1] + values[k])
            if not values[k - 1] < cut:  # equal neighbours (a lattice plane straddles k)
                cut = values[k]
    low_box, high_box = box.copy(), box.copy()
    low_box[3 + axis] = cut
    high_box[axis] = cut
    on_low = points[:, axis] < cut
    _bisect(points[on_low], first, left, low_box, boxes)
    _bisect(points[~on_low], first + left, count - left, high_box, boxes)


def imbalance(counts) -> float:
    """max / mean of the particle counts per process (1 = perfectly balanced)."""
    counts = np.asarray(counts, dtype=np.float64)
    mean = counts.mean()
    return float(counts.max() / mean) if mean > 0 else 1.0


def distance_to_box(points, box) -> np.ndarray:
    """Euclidean distance of each point (N, 3) to an axis-aligned box (0 inside it)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    gap = np.maximum(0.0, np.maximum(box[:3] - points, points - box[3:]))
    return np.sqrt(np.sum(gap * gap, axis=1))
