#!/usr/bin/env python3
"""Writes the anatomy-like meshes of this folder (closed, consistently oriented: counter-clockwise
seen from outside), from geometry alone: nothing is downloaded. Standard library only; the same
numbers give the same files byte for byte.

    python3 assets/meshes/make_meshes.py   # rewrites liver.obj, vessel.stl, dome.obj

Units: metres, in each mesh's own frame (a scene places it with `position` and `rpy_deg`).
"""

from __future__ import annotations

import math
import struct
from pathlib import Path

HERE = Path(__file__).resolve().parent


def lat_long(n_theta: int, n_phi: int, radius_at) -> tuple[list, list]:
    """A closed star-shaped surface: `radius_at(theta, phi)` along each direction, `n_phi` rings
    from pole to pole (poles included), `n_theta` points per ring: 2·n_theta·(n_phi − 2)
    triangles."""
    vertices = []
    for j in range(n_phi):
        phi = math.pi * j / (n_phi - 1)
        ring = [0.0] if j in (0, n_phi - 1) else [2 * math.pi * i / n_theta for i in range(n_theta)]
        for theta in ring:
            d = (math.sin(phi) * math.cos(theta), math.sin(phi) * math.sin(theta), math.cos(phi))
            r = radius_at(theta, phi, d)
            vertices.append(tuple(r_k for r_k in r))
    top, bottom = 0, len(vertices) - 1

    def ring_index(j: int, i: int) -> int:
        return 1 + (j - 1) * n_theta + (i % n_theta)

    triangles = []
    for i in range(n_theta):
        triangles.append((top, ring_index(1, i), ring_index(1, i + 1)))
    for j in range(1, n_phi - 2):
        for i in range(n_theta):
            a, b = ring_index(j, i), ring_index(j, i + 1)
            c, d = ring_index(j + 1, i), ring_index(j + 1, i + 1)
            triangles.append((a, c, d))
            triangles.append((a, d, b))
    for i in range(n_theta):
        triangles.append((bottom, ring_index(n_phi - 2, i + 1), ring_index(n_phi - 2, i)))
    return vertices, triangles


def liver() -> tuple[list, list]:
    """A liver-like blob: an ellipsoid (16 × 10 × 7 cm) with a lobe and a dent, 10 000
    triangles."""

    def at(theta, phi, d):
        x, y, z = d
        bump = 1.0 + 0.18 * math.exp(-((x - 0.6) ** 2 + (y + 0.3) ** 2) * 4.0)  # right lobe
        dent = 1.0 - 0.12 * math.exp(-((x + 0.2) ** 2 + (z + 0.9) ** 2) * 6.0)  # hilum below
        wave = 1.0 + 0.03 * math.sin(3 * theta) * math.sin(phi) ** 2
        s = bump * dent * wave
        return (0.08 * x * s, 0.05 * y * s, 0.035 * z * s)

    return lat_long(100, 52, at)


def vessel() -> tuple[list, list]:
    """A vessel: a tube of radius 3 mm along a planar spline 20 cm long, closed by flat caps."""
    n_along, n_around, radius = 96, 16, 0.003
    # A Catmull–Rom spline through these points (m), in the x–y plane with a small rise.
    knots = [(-0.10, 0.0, 0.0), (-0.05, 0.02, 0.004), (0.0, -0.01, 0.006), (0.05, 0.015, 0.002),
             (0.10, 0.0, 0.0)]

    def spline(u: float) -> tuple:
        seg = min(int(u * (len(knots) - 1)), len(knots) - 2)
        t = u * (len(knots) - 1) - seg
        p0 = knots[max(seg - 1, 0)]
        p1, p2 = knots[seg], knots[seg + 1]
        p3 = knots[min(seg + 2, len(knots) - 1)]
        return tuple(0.5 * (2 * b + (-a + c) * t + (2 * a - 5 * b + 4 * c - d) * t * t
                            + (-a + 3 * b - 3 * c + d) * t ** 3)
                     for a, b, c, d in zip(p0, p1, p2, p3))

    def sub(a, b):
        return tuple(x - y for x, y in zip(a, b))

    def cross(a, b):
        return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])

    def unit(a):
        n = math.sqrt(sum(x * x for x in a))
        return tuple(x / n for x in a)

    centres = [spline(k / (n_along - 1)) for k in range(n_along)]
    vertices = []
    for k, c in enumerate(centres):
        tangent = unit(sub(centres[min(k + 1, n_along - 1)], centres[max(k - 1, 0)]))
        side = unit(cross((0.0, 0.0, 1.0), tangent))
        up = cross(tangent, side)
        for i in range(n_around):
            a = 2 * math.pi * i / n_around
            vertices.append(tuple(c[m] + radius * (math.cos(a) * side[m] + math.sin(a) * up[m])
                                  for m in range(3)))
    start, end = len(vertices), len(vertices) + 1
    vertices += [centres[0], centres[-1]]
    triangles = []
    for k in range(n_along - 1):
        for i in range(n_around):
            a, b = k * n_around + i, k * n_around + (i + 1) % n_around
            c, d = a + n_around, b + n_around
            triangles += [(a, b, d), (a, d, c)]
    last = (n_along - 1) * n_around
    for i in range(n_around):
        j = (i + 1) % n_around
        triangles.append((start, j, i))
        triangles.append((end, last + i, last + j))
    return vertices, triangles


def dome() -> tuple[list, list]:
    """The insufflated abdominal wall seen from inside: a shell 1 cm thick over a half-ellipsoid
    cavity (30 × 24 cm across, 10 cm high), its rim at z = 0, the cavity below the shell."""
    n_theta, n_phi = 64, 24
    outer = (0.16, 0.13, 0.11)
    inner = (0.15, 0.12, 0.10)
    vertices = [(0.0, 0.0, outer[2]), (0.0, 0.0, inner[2])]

    def ring(axes, phi):
        return [(axes[0] * math.sin(phi) * math.cos(2 * math.pi * i / n_theta),
                 axes[1] * math.sin(phi) * math.sin(2 * math.pi * i / n_theta),
                 axes[2] * math.cos(phi)) for i in range(n_theta)]

    for axes in (outer, inner):
        for j in range(1, n_phi + 1):
            vertices += ring(axes, 0.5 * math.pi * j / n_phi)

    def o(j, i):  # outer ring j (1..n_phi), point i
        return 2 + (j - 1) * n_theta + i % n_theta

    def n(j, i):
        return 2 + (n_phi + j - 1) * n_theta + i % n_theta

    triangles = []
    for i in range(n_theta):
        triangles.append((0, o(1, i), o(1, i + 1)))  # outer: seen from outside (above)
        triangles.append((1, n(1, i + 1), n(1, i)))  # inner: seen from the cavity (below)
    for j in range(1, n_phi):
        for i in range(n_theta):
            triangles += [(o(j, i), o(j + 1, i), o(j + 1, i + 1)),
                          (o(j, i), o(j + 1, i + 1), o(j, i + 1))]
            triangles += [(n(j, i), n(j + 1, i + 1), n(j + 1, i)),
                          (n(j, i), n(j, i + 1), n(j + 1, i + 1))]
    for i in range(n_theta):  # the rim, joining the two at z = 0
        triangles += [(o(n_phi, i), n(n_phi, i), n(n_phi, i + 1)),
                      (o(n_phi, i), n(n_phi, i + 1), o(n_phi, i + 1))]
    return vertices, triangles


def write_obj(path: Path, vertices, triangles, comment: str) -> None:
    lines = [f"# {comment}", "# made by make_meshes.py; metres"]
    lines += [f"v {x:.7f} {y:.7f} {z:.7f}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in triangles]
    path.write_text("\n".join(lines) + "\n")


def write_binary_stl(path: Path, vertices, triangles, comment: str) -> None:
    header = f"{comment}; made by make_meshes.py; metres".encode()[:80].ljust(80, b" ")
    out = [header, struct.pack("<I", len(triangles))]
    for t in triangles:
        p = [vertices[k] for k in t]
        u = [p[1][m] - p[0][m] for m in range(3)]
        v = [p[2][m] - p[0][m] for m in range(3)]
        nrm = (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
        length = math.sqrt(sum(x * x for x in nrm)) or 1.0
        out.append(struct.pack("<3f", *(x / length for x in nrm)))
        for q in p:
            out.append(struct.pack("<3f", *q))
        out.append(struct.pack("<H", 0))
    path.write_bytes(b"".join(out))


if __name__ == "__main__":
    write_obj(HERE / "liver.obj", *liver(), "a liver-like blob, 10000 triangles")
    write_binary_stl(HERE / "vessel.stl", *vessel(), "a vessel: a 3 mm tube along a spline")
    write_obj(HERE / "dome.obj", *dome(), "an insufflated abdominal wall, 1 cm thick")
    for name in ("liver.obj", "vessel.stl", "dome.obj"):
        print(name, (HERE / name).stat().st_size, "bytes")
