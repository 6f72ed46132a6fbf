"""The camera's raster and the LiDAR's ray cast as compiled loops (sensors/camera.py, sensors/lidar.py), with their
arithmetic and their segment tests in their order."""

from __future__ import annotations

import numpy as np

from urbanexp.envs.kernels.arith import _dot, jit


@jit
def camera_image(
    grid, ego, rotation, origin, resolution, labels, route, colours, route_layer, road, off_road, boxes, cos,
    sin, box_colours, rounding,
):  # fmt: skip
    """sensors/camera.py ``camera_frame`` before the weather: the world raster's label (or the route) under
    every pixel of ``grid`` (H, W, 2), then each box (x, y, heading, length, width, in the ego frame) painted
    over it in order with its colour, with camera_frame's arithmetic."""
    h, w = grid.shape[0], grid.shape[1]
    image = np.empty((h, w, 3), dtype=np.uint8)
    nx, ny = labels.shape[0], labels.shape[1]
    for a in range(h):
        for b in range(w):
            g0, g1 = grid[a, b, 0], grid[a, b, 1]
            x = ego[0] + _dot(g0, g1, rotation[0, 0], rotation[1, 0], rounding)
            y = ego[1] + _dot(g0, g1, rotation[0, 1], rotation[1, 1], rounding)
            ix = np.int64(np.floor((x - origin[0]) / resolution))
            iy = np.int64(np.floor((y - origin[1]) / resolution))
            layer = off_road
            if 0 <= ix < nx and 0 <= iy < ny:
                layer = labels[ix, iy]
                if route[ix, iy] and layer == road:
                    layer = route_layer
            image[a, b, 0], image[a, b, 1], image[a, b, 2] = colours[layer, 0], colours[layer, 1], colours[layer, 2]
    for k in range(boxes.shape[0]):
        bx, by, length, width = boxes[k, 0], boxes[k, 1], boxes[k, 3], boxes[k, 4]
        reach = (length + width) / 2 + 1e-6
        for a in range(h):
            if abs(grid[a, 0, 0] - bx) > reach:
                continue
            for b in range(w):
                if abs(grid[0, b, 1] - by) > reach:
                    continue
                d0, d1 = grid[a, b, 0] - bx, grid[a, b, 1] - by
                along = d0 * cos[k] + d1 * sin[k]
                across = -d0 * sin[k] + d1 * cos[k]
                if abs(along) <= length / 2 and abs(across) <= width / 2:
                    image[a, b, 0], image[a, b, 1], image[a, b, 2] = (
                        box_colours[k, 0], box_colours[k, 1], box_colours[k, 2],
                    )  # fmt: skip
    return image


@jit
def _append(out, kinds, count, x0, y0, x1, y1, kind, ego):
    out[count, 0], out[count, 1], out[count, 2], out[count, 3] = x0 - ego[0], y0 - ego[1], x1 - x0, y1 - y0
    kinds[count] = kind
    return count + 1


@jit
def lidar_cast(directions, ego, curbs, vehicle_corners, obstacle_corners, reach, codes, nothing):
    """sensors/lidar.py ``lidar_scan``'s nearest hits: for each ray (unit ``directions``, from ``ego``), the
    nearest of the segments ``_segments_near`` keeps (its tests, its order: the curbs, then the vehicles' and
    the obstacles' box edges; ``codes``: their hit kinds) hit before ``reach``: (distance, kind), or (reach,
    ``nothing``)."""
    total = curbs.shape[0] + 4 * (vehicle_corners.shape[0] + obstacle_corners.shape[0])
    segments, kinds = np.empty((total, 4)), np.empty(total)
    m = 0
    for j in range(curbs.shape[0]):
        x0, y0, x1, y1 = curbs[j, 0], curbs[j, 1], curbs[j, 2], curbs[j, 3]
        mx, my = 0.5 * (x0 + x1) - ego[0], 0.5 * (y0 + y1) - ego[1]
        half = 0.5 * np.sqrt((x1 - x0) * (x1 - x0) + (y1 - y0) * (y1 - y0))
        if np.sqrt(mx * mx + my * my) - half < reach:
            m = _append(segments, kinds, m, x0, y0, x1, y1, codes[0], ego)
    for corners, code in ((vehicle_corners, codes[1]), (obstacle_corners, codes[2])):
        for b in range(corners.shape[0]):
            cx = (((corners[b, 0, 0] + corners[b, 1, 0]) + corners[b, 2, 0]) + corners[b, 3, 0]) / 4
            cy = (((corners[b, 0, 1] + corners[b, 1, 1]) + corners[b, 2, 1]) + corners[b, 3, 1]) / 4
            cx, cy = cx - ego[0], cy - ego[1]
            if not np.sqrt(cx * cx + cy * cy) < reach + 5.0:
                continue
            for c in range(4):
                d = (c + 1) % 4
                m = _append(segments, kinds, m, corners[b, c, 0], corners[b, c, 1], corners[b, d, 0],
                            corners[b, d, 1], code, ego)  # fmt: skip
    rays = directions.shape[0]
    t, kind = np.full(rays, reach), np.full(rays, nothing)
    for i in range(rays):
        d0, d1 = directions[i, 0], directions[i, 1]
        best, which = np.inf, -1
        for j in range(m):
            a0, a1, e0, e1 = segments[j, 0], segments[j, 1], segments[j, 2], segments[j, 3]
            denom = d0 * e1 - d1 * e0
            if not abs(denom) > 1e-9:
                continue
            tt = (a0 * e1 - a1 * e0) / denom
            ss = (a0 * d1 - a1 * d0) / denom
            if tt > 0 and ss >= 0 and ss <= 1 and tt < reach and tt < best:
                best, which = tt, j
        if which >= 0:
            t[i], kind[i] = best, kinds[which]
    return t, kind
