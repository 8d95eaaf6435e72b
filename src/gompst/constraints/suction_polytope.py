"""An inscribed polytope of the multimodal suction region, for linear (TOPP-RA) constraints.

GOMP-FIT's multimodal model (:class:`gompst.constraints.analytic.MultimodalConstraint`) accepts a
specific force ``s`` (tool frame, m/s²) when ``‖s‖ ≤ p(min(θ, θ_max))``, ``θ`` the angle between
``s`` and the suction normal ``n_obj = −z_tool``: a solid of revolution about the tool z axis. Its
meridian section is *not* convex (where ``p`` rises steeply, θ ≈ 20–100° for this project's fits),
so the hull of boundary points would reach outside it. :class:`SuctionPolytope` is built in two
steps: a convex polygon inside the meridian section with vertices on the rays ``θ_i = iπ/n_polar``
(:func:`_convex_meridian`), then that polygon revolved: each vertex becomes a ring of ``azimuths``
points (a regular polygon inscribed in its circle, rings staggered by half a step), and the faces
``n_k · s ≤ h_k`` are their convex hull (``scipy.spatial.ConvexHull``). The result is inside the
revolved polygon, hence inside the model. As linear inequalities in ``s`` it turns the suction
bound into a linear second-order path constraint (TOPP-RA).

The approximation error is stated as ``volume_fraction`` (the polytope's volume over the region's)
and ``radial_error``: the largest shortfall ``1 − r_P(u)/p(θ(u))`` of the polytope's radius against
the model's over a dense set of directions ``u`` (the same check confirms no direction reaches
outside; were one to, the whole polytope is shrunk by that ratio).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull

from gompst.constraints.analytic import multimodal_limit
from gompst.constraints.multimodal_model import load_vectors
from gompst.constraints.suction import load_angle

__all__ = ["SuctionPolytope", "fibonacci_directions"]

#: Directions the radial error is measured on (deterministic Fibonacci sphere).
ERROR_DIRECTIONS = 20_000


def fibonacci_directions(n: int) -> np.ndarray:
    """(n, 3) unit vectors spread evenly over the sphere (Fibonacci lattice, deterministic)."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = math.pi * (3.0 - math.sqrt(5.0)) * k
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


@dataclass(frozen=True)
class SuctionPolytope:
    """``{s : normals @ s ≤ offsets}`` (tool frame, m/s²) inside ``‖s‖ ≤ p(min(θ, θ_max))``.

    ``normals`` (K, 3) unit outward, ``offsets`` (K,) m/s² (> 0: the free-fall point s = 0 is
    inside), ``vertices`` (V, 3) on the model's boundary, ``radial_error`` the largest relative
    radial shortfall against the model (see the module text), ``volume_fraction`` its volume
    over the model region's, ``coeffs`` / ``theta_max_rad``
    the model it approximates.
    """

    normals: np.ndarray
    offsets: np.ndarray
    vertices: np.ndarray
    radial_error: float
    volume_fraction: float
    coeffs: np.ndarray
    theta_max_rad: float

    @classmethod
    def inscribed(
        cls, coeffs: np.ndarray, theta_max_rad: float, *, n_polar: int, azimuths: int
    ) -> SuctionPolytope:
        """The inner polytope of the multimodal model ``p`` (coefficients increasing powers of θ
        in rad, held beyond ``theta_max_rad``) on rings ``θ_i = iπ/n_polar`` of ``azimuths``
        points (see the module text). Raises ``ValueError`` for ``n_polar < 2``, ``azimuths < 3``
        or a non-positive ``p``."""
        if n_polar < 2 or azimuths < 3:
            raise ValueError(f"need n_polar >= 2 and azimuths >= 3, got {n_polar}, {azimuths}")
        coeffs = np.asarray(coeffs, dtype=float)
        theta, radius = _convex_meridian(coeffs, float(theta_max_rad), n_polar)
        points = []
        step = 2.0 * math.pi / azimuths
        for i, (th, r) in enumerate(zip(theta, radius, strict=True)):
            if min(th, math.pi - th) < 1e-12:
                points.append(load_vectors(th, r, 0.0))  # a pole
                continue
            # the ring: a regular polygon inscribed in the meridian polygon's circle of revolution
            psi = step * (np.arange(azimuths) + 0.5 * (i % 2))
            points.extend(load_vectors(th, r, float(p)) for p in psi)
        vertices = np.asarray(points)
        eq = ConvexHull(vertices).equations  # n·x + d ≤ 0 inside, n unit
        eq = np.unique(np.round(eq, 12), axis=0)  # merge the coplanar triangles of one facet
        normals, offsets = eq[:, :3], -eq[:, 3]
        if not np.all(offsets > 0):
            raise ValueError("the polytope does not contain s = 0 (free fall)")
        poly = cls(normals, offsets, vertices, 0.0, 1.0, coeffs, float(theta_max_rad))
        ratio = poly.radial_ratio(fibonacci_directions(ERROR_DIRECTIONS))
        # The meridian polygon was checked on a finite θ grid: shrink by what the dense 3-D
        # check still finds outside (none found so far; kept so the result is inner regardless).
        shrink = max(1.0, float(ratio.max()))
        # region volume (2π/3) ∫ p(θ)³ sin θ dθ, by the trapezoid rule on a fine θ grid
        fine = np.linspace(0.0, math.pi, 4001)
        p_fine, _ = multimodal_limit(fine, coeffs, theta_max_rad)
        region = 2.0 * math.pi / 3.0 * np.trapezoid(p_fine**3 * np.sin(fine), fine)
        volume = ConvexHull(vertices / shrink).volume
        return cls(
            normals,
            offsets / shrink,
            vertices / shrink,
            float(1.0 - ratio.min() / shrink),
            float(volume / region),
            coeffs,
            poly.theta_max_rad,
        )

    @property
    def n_faces(self) -> int:
        return int(self.normals.shape[0])

    def radial_ratio(self, directions: np.ndarray) -> np.ndarray:
        """(N,) the polytope's radius along unit ``directions`` (N, 3) over the model's
        ``p(θ)`` there (≤ 1 for an inner approximation)."""
        u = np.asarray(directions, dtype=float)
        proj = u @ self.normals.T  # (N, K)
        with np.errstate(divide="ignore"):
            reach = np.where(proj > 1e-12, self.offsets / np.where(proj > 1e-12, proj, 1.0), np.inf)
        theta, _ = load_angle(u)
        limit, _ = multimodal_limit(theta, self.coeffs, self.theta_max_rad)
        return reach.min(axis=1) / limit

    def contains(self, s: np.ndarray, tol: float = 0.0) -> np.ndarray:
        """(N,) whether each specific force ``s`` (N, 3) satisfies every face (within ``tol``
        m/s²)."""
        s = np.asarray(s, dtype=float).reshape(-1, 3)
        return np.all(s @ self.normals.T <= self.offsets + tol, axis=1)


def _convex_meridian(
    coeffs: np.ndarray, theta_max_rad: float, n_polar: int, samples_per_edge: int = 64
) -> tuple[np.ndarray, np.ndarray]:
    """Angles θ (rad, from n_obj) and radii (m/s²) of a convex polygon inside the meridian
    section ``r ≤ p(θ)`` (mirrored about the axis), vertices on the rays ``θ_i = iπ/n_polar``.

    The section is not convex where ``p`` rises steeply (``r² + 2r'² − r r'' < 0``, θ ≈ 20–100°
    for this project's fits), so the boundary points alone would bulge out of it. Starting on the
    boundary, every chord of the convex hull that leaves the section (checked on
    ``samples_per_edge`` rays) has both its ends pulled in until it fits; the hull is re-taken
    until no chord leaves. Radii only shrink and the section contains a disc about s = 0, so this
    ends.
    """
    theta = np.linspace(0.0, math.pi, n_polar + 1)
    radius, _ = multimodal_limit(theta, coeffs, theta_max_rad)
    if not np.all(radius > 0):
        raise ValueError(f"multimodal limit must be > 0 for every θ, got min {radius.min()}")
    radius = radius.copy()
    # mirror onto (π, 2π) so that the corners at the poles are judged too
    angles = np.concatenate([theta, 2.0 * math.pi - theta[-2:0:-1]])
    mirror = np.concatenate([np.arange(n_polar + 1), np.arange(n_polar - 1, 0, -1)])
    for _ in range(10_000):
        r = radius[mirror]
        xy = np.stack([r * np.sin(angles), r * np.cos(angles)], axis=1)
        hull = ConvexHull(xy).vertices  # counter-clockwise
        worst = 1.0
        for a, b in zip(hull, np.roll(hull, -1), strict=True):
            lo, hi = angles[a], angles[b]
            if hi <= lo:
                lo, hi = hi, lo
            if hi - lo > math.pi:  # the edge across θ = 0
                lo, hi = hi, lo + 2.0 * math.pi
            rays = np.linspace(lo, hi, samples_per_edge)
            u = np.stack([np.sin(rays), np.cos(rays)], axis=1)
            edge = xy[b] - xy[a]
            normal = np.array([edge[1], -edge[0]])
            chord = (normal @ xy[a]) / (u @ normal)
            folded = np.where(
                rays % (2 * math.pi) > math.pi,
                2 * math.pi - rays % (2 * math.pi),
                rays % (2 * math.pi),
            )
            limit, _ = multimodal_limit(folded, coeffs, theta_max_rad)
            excess = float(np.max(np.abs(chord) / limit))
            if excess > 1.0 + 1e-12:
                worst = max(worst, excess)
                for k in (a, b):
                    radius[mirror[k]] /= math.sqrt(excess)
        if worst <= 1.0 + 1e-12:
            keep = np.unique(mirror[hull])
            return theta[keep], radius[keep]
    raise ValueError("no convex meridian polygon found")  # pragma: no cover - bounded above
