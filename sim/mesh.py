"""Unstructured triangle meshes: fast point location and barycentric weights, and graded meshes.

:class:`TriangleLocator` answers "which triangle holds (x, y), with which weights on its three
nodes" for one point in a few microseconds (pure Python on cached coefficients) and for 100,000
points in a few tens of milliseconds (numpy). A regular grid of cells lists, for each cell, every
triangle whose bounding box touches it, so the search is exact: a point outside every triangle is
reported as outside (-1), never snapped to the nearest one.

:func:`graded_mesh` builds the kind of mesh FVCOM models use: fine near a point of interest (the
vent), coarsening with distance, as concentric rings of nodes triangulated by Delaunay.
"""

from __future__ import annotations

import math
from bisect import bisect_right

import numpy as np
from scipy.spatial import Delaunay

#: barycentric weights may be this far below zero and the point still counts as inside (edges)
INSIDE_TOLERANCE = 1e-9


class TriangleLocator:
    """Point location on a triangle mesh.

    ``node_xy``: (n_node, 2) metres; ``triangles``: (n_tri, 3) 0-based node indices.
    Degenerate (zero-area) triangles are never reported as hosts.
    """

    def __init__(self, node_xy: np.ndarray, triangles: np.ndarray, cells_per_triangle: float = 2.0) -> None:
        node_xy = np.asarray(node_xy, dtype=float)
        triangles = np.asarray(triangles, dtype=np.int64)
        self.node_xy = node_xy
        self.triangles = triangles
        p1, p2, p3 = (node_xy[triangles[:, i]] for i in range(3))
        # lambda_{1,2} = Tinv @ (p - p3), Tinv = inverse of [[x1-x3, x2-x3], [y1-y3, y2-y3]]
        a, b = p1[:, 0] - p3[:, 0], p2[:, 0] - p3[:, 0]
        c, d = p1[:, 1] - p3[:, 1], p2[:, 1] - p3[:, 1]
        with np.errstate(over="ignore", invalid="ignore"):  # coordinates too large overflow: no valid triangle
            det = a * d - b * c
            scale = np.maximum(np.abs(a * a + b * b + c * c + d * d), 1e-300)
            valid = np.abs(det) > 1e-12 * scale
        safe = np.where(valid, det, 1.0)
        inv = np.stack([d / safe, -b / safe, -c / safe, a / safe], axis=1)
        inv[~valid] = np.nan  # NaN weights never pass the inside test
        self._inv = inv
        self._p3 = p3.copy()

        lo = node_xy.min(axis=0)
        hi = node_xy.max(axis=0)
        span = np.maximum(hi - lo, 1e-6)
        n_cells = max(1.0, cells_per_triangle * len(triangles))
        cell = math.sqrt(span[0] * span[1] / n_cells) if span.min() > 1e-6 else float(span.max())
        self._x0, self._y0, self._cell = float(lo[0]), float(lo[1]), float(cell)
        self._nx = int(span[0] // cell) + 1
        self._ny = int(span[1] // cell) + 1

        tri_lo = np.minimum(np.minimum(p1, p2), p3)
        tri_hi = np.maximum(np.maximum(p1, p2), p3)
        ix0, iy0 = self._cell_index(tri_lo[:, 0], tri_lo[:, 1])
        ix1, iy1 = self._cell_index(tri_hi[:, 0], tri_hi[:, 1])
        nx_t, ny_t = ix1 - ix0 + 1, iy1 - iy0 + 1
        count = np.where(valid, nx_t * ny_t, 0)
        tri_id = np.repeat(np.arange(len(triangles)), count)
        start = np.repeat(np.cumsum(count) - count, count)
        local = np.arange(len(tri_id)) - start
        cx = ix0[tri_id] + local % nx_t[tri_id]
        cy = iy0[tri_id] + local // nx_t[tri_id]
        cell_id = cy * self._nx + cx
        order = np.argsort(cell_id, kind="stable")
        self._cand = tri_id[order]
        self._offsets = np.searchsorted(cell_id[order], np.arange(self._nx * self._ny + 1))
        self._counts = np.diff(self._offsets)
        # pure-Python copies for the scalar path
        self._cell_lists = [self._cand[self._offsets[i]:self._offsets[i + 1]].tolist()
                            for i in range(self._nx * self._ny)]
        self._coef = [tuple(row) for row in np.column_stack([inv, p3]).tolist()]
        self._last = -1

    def _cell_index(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ix = np.clip(((x - self._x0) // self._cell).astype(np.int64), 0, self._nx - 1)
        iy = np.clip(((y - self._y0) // self._cell).astype(np.int64), 0, self._ny - 1)
        return ix, iy

    def _weights_scalar(self, tri: int, x: float, y: float) -> tuple[float, float, float] | None:
        i00, i01, i10, i11, x3, y3 = self._coef[tri]
        dx, dy = x - x3, y - y3
        l1 = i00 * dx + i01 * dy
        l2 = i10 * dx + i11 * dy
        l3 = 1.0 - l1 - l2
        if l1 >= -INSIDE_TOLERANCE and l2 >= -INSIDE_TOLERANCE and l3 >= -INSIDE_TOLERANCE:
            return l1, l2, l3
        return None

    def locate_scalar(self, x: float, y: float) -> tuple[int, tuple[float, float, float]]:
        """Host triangle and weights of one point; (-1, (nan, nan, nan)) outside the mesh."""
        last = self._last
        if last >= 0:
            w = self._weights_scalar(last, x, y)
            if w is not None:
                return last, w
        fx = (x - self._x0) / self._cell
        fy = (y - self._y0) / self._cell
        if not (0.0 <= fx < self._nx + 1e-9 and 0.0 <= fy < self._ny + 1e-9):  # also rejects NaN
            return -1, (math.nan, math.nan, math.nan)
        ix = min(int(fx), self._nx - 1)
        iy = min(int(fy), self._ny - 1)
        for tri in self._cell_lists[iy * self._nx + ix]:
            w = self._weights_scalar(tri, x, y)
            if w is not None:
                self._last = tri
                return tri, w
        return -1, (math.nan, math.nan, math.nan)

    def locate(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Host triangles (n,) (-1 outside) and barycentric weights (n, 3) (NaN outside) of points."""
        x = np.asarray(x, dtype=float).ravel()
        y = np.asarray(y, dtype=float).ravel()
        n = len(x)
        host = np.full(n, -1, dtype=np.int64)
        weights = np.full((n, 3), np.nan)
        fx = (x - self._x0) / self._cell
        fy = (y - self._y0) / self._cell
        inside_grid = (fx >= 0) & (fx < self._nx + 1e-9) & (fy >= 0) & (fy < self._ny + 1e-9)
        pts = np.flatnonzero(inside_grid)
        cell = (np.minimum(fy[pts].astype(np.int64), self._ny - 1) * self._nx
                + np.minimum(fx[pts].astype(np.int64), self._nx - 1))
        j = 0
        while len(pts):
            has = self._counts[cell] > j
            pts, cell = pts[has], cell[has]
            if not len(pts):
                break
            tri = self._cand[self._offsets[cell] + j]
            inv = self._inv[tri]
            dx = x[pts] - self._p3[tri, 0]
            dy = y[pts] - self._p3[tri, 1]
            l1 = inv[:, 0] * dx + inv[:, 1] * dy
            l2 = inv[:, 2] * dx + inv[:, 3] * dy
            l3 = 1.0 - l1 - l2
            ok = (l1 >= -INSIDE_TOLERANCE) & (l2 >= -INSIDE_TOLERANCE) & (l3 >= -INSIDE_TOLERANCE)
            found = pts[ok]
            host[found] = tri[ok]
            weights[found] = np.column_stack([l1[ok], l2[ok], l3[ok]])
            pts, cell = pts[~ok], cell[~ok]
            j += 1
        return host, weights


def _spacing(r: float, near_m: float, far_m: float, near_radius_m: float, growth_m: float) -> float:
    """Target node spacing (m) at distance ``r`` (m) from the refinement centre."""
    if r <= near_radius_m:
        return near_m
    f = min(1.0, (r - near_radius_m) / max(growth_m, 1e-9))
    return near_m + (far_m - near_m) * f


def graded_mesh(centre: tuple[float, float], width_m: float, height_m: float, near_m: float,
                far_m: float, near_radius_m: float, growth_m: float,
                rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Nodes (n, 2) and triangles (m, 3) covering the rectangle ``width_m`` x ``height_m`` centred on ``centre``.

    Node spacing is ``near_m`` within ``near_radius_m`` of the centre and grows linearly to
    ``far_m`` over the next ``growth_m``. Nodes sit on concentric rings (the centre itself is a
    node, so the source is one), with a little seeded angular jitter; the rectangle's edges get
    their own nodes at the local spacing; Delaunay triangulates the lot.
    """
    cx, cy = centre
    hw, hh = width_m / 2.0, height_m / 2.0
    r_max = math.hypot(hw, hh)
    pts: list[np.ndarray] = [np.array([[cx, cy]])]
    r = near_m
    ring = 0
    while r < r_max:
        s = _spacing(r, near_m, far_m, near_radius_m, growth_m)
        n = max(6, int(round(2 * math.pi * r / s)))
        theta = (np.arange(n) + 0.5 * (ring % 2) + rng.uniform(-0.15, 0.15, n)) * (2 * math.pi / n)
        ring_pts = np.column_stack([cx + r * np.cos(theta), cy + r * np.sin(theta)])
        margin = 0.45 * s
        keep = (np.abs(ring_pts[:, 0] - cx) < hw - margin) & (np.abs(ring_pts[:, 1] - cy) < hh - margin)
        pts.append(ring_pts[keep])
        r += _spacing(r + 0.5 * s, near_m, far_m, near_radius_m, growth_m) * math.sqrt(3) / 2
        ring += 1
    # boundary: walk each edge with the local spacing
    corners = [(cx - hw, cy - hh), (cx + hw, cy - hh), (cx + hw, cy + hh), (cx - hw, cy + hh)]
    for (x0, y0), (x1, y1) in zip(corners, corners[1:] + corners[:1]):
        length = math.hypot(x1 - x0, y1 - y0)
        positions = [0.0]
        while positions[-1] < length:
            px = x0 + (x1 - x0) * positions[-1] / length
            py = y0 + (y1 - y0) * positions[-1] / length
            positions.append(positions[-1] + _spacing(math.hypot(px - cx, py - cy), near_m, far_m,
                                                      near_radius_m, growth_m))
        # squeeze the steps so the last one lands exactly on the next corner (which starts the next edge)
        steps = np.array(positions[:-1]) * (length / positions[-1])
        pts.append(np.column_stack([x0 + (x1 - x0) * steps / length, y0 + (y1 - y0) * steps / length]))
    nodes = np.vstack(pts)
    tri = Delaunay(nodes).simplices.astype(np.int64)
    # drop slivers Delaunay can leave along the straight boundary
    p1, p2, p3 = nodes[tri[:, 0]], nodes[tri[:, 1]], nodes[tri[:, 2]]
    area = 0.5 * np.abs((p2[:, 0] - p1[:, 0]) * (p3[:, 1] - p1[:, 1]) - (p3[:, 0] - p1[:, 0]) * (p2[:, 1] - p1[:, 1]))
    tri = tri[area > 1e-6 * near_m * near_m]
    return nodes, tri


def element_neighbours(triangles: np.ndarray) -> np.ndarray:
    """(m, 3) neighbour triangle across the edge opposite each node, -1 on the boundary (FVCOM ``nbe``, 0-based)."""
    m = len(triangles)
    edges: dict[tuple[int, int], tuple[int, int]] = {}
    nbe = np.full((m, 3), -1, dtype=np.int64)
    for t, (a, b, c) in enumerate(triangles.tolist()):
        for k, (u, v) in enumerate(((b, c), (c, a), (a, b))):
            key = (u, v) if u < v else (v, u)
            other = edges.pop(key, None)
            if other is None:
                edges[key] = (t, k)
            else:
                nbe[t, k] = other[0]
                nbe[other[0], other[1]] = t
    return nbe


def bisect_interval(values: list[float], v: float) -> int:
    """Index i with values[i] <= v < values[i+1], clipped to [0, len(values) - 2] (sorted list)."""
    i = bisect_right(values, v) - 1
    return 0 if i < 0 else min(i, len(values) - 2)
