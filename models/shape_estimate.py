"""A graspable shape estimated from one depth view, and how good it is when the truth is known.

Two methods (`EstimateSettings.method`), sharing steps 1-4:

1. The visible points P (the cloud, z clipped to >= 0: objects rest on the
   table z = 0).
2. Mirror symmetry completes the unseen back (Bohg et al., "Mind the gap -
   robotic grasping under incomplete observation", ICRA 2011): P is mirrored
   about a vertical plane whose normal is the horizontal view direction v,
   turned about world z by up to `plane_angle_deg`, at an offset along the
   normal; both are searched. A mirrored point the camera would have seen (it
   projects in front of the measured depth, or onto a pixel that sees past the
   object, table or background, or outside an image that holds the whole
   silhouette) contradicts the view: the plane with the fewest contradictions
   wins, at the middle of the tied offsets. So the plane lies behind the
   visible surface (too near, the mirror image would stand in front of it) and
   not too far back (from an elevated camera the back of too deep an object
   would rise above the top of the silhouette).
3. Table points: P and its mirror image dropped to z = 0, where the camera
   could not have seen them (hidden behind or under the object), so the
   estimate stands on the table where the view allows.
4. The convex hull H of P and the uncontradicted mirror and table points.

- 'hull' (symmetric hull): H is the estimate, one convex piece.
- 'carved' (default): H minus the space the camera saw empty. H is voxelised
  (`voxel`, in a frame aligned with the mirror plane), every voxel whose centre
  `seen_free` says the camera saw through is removed (this opens the visible
  concavities the hull bridges), and the remaining voxels are split into
  convex pieces by recursive axis-aligned cuts (a small approximate convex
  decomposition, in the spirit of V-HACD's plane cuts): the piece whose hull
  holds the most empty volume is cut where the two halves' hulls are
  smallest, until every piece fills `min_fill` of its hull or there are
  `max_pieces`. Each piece is the hull of its voxels' corners, cut back to H.

Why convex pieces built this way: the planner collides its hand with convex
pieces (the engines' Drake Convex / MuJoCo mesh geoms), so the estimate must be
closed convex solids, whatever the noise; a hull of points errs outward
(covering the true object) where meshing a partial cloud errs by holes; and
carving by the view's free space is the one non-convex information a single
view gives for sure. Measured with `python -m coorgrasp_drake.models.single_view`
(320x240, 1 mm noise, seeds 0-2, median [p10, p90]): on primitives:0-19 both
methods give IoU 0.85 [0.81, 0.90] with 97 % of the true volume covered; on
random_urdfs:0-19 (true volume a median 57 % of their hull's, planner-notes
section 1) carving raises the IoU from 0.53 [0.37, 0.72] to 0.66 [0.48, 0.80]
at the same coverage (99 %), with 12 pieces for most objects. It runs
in-process in 0.1-0.6 s (no CoACD child, no meshing of the cloud).

Quality (`shape_quality`, when the truth is known): IoU, volume ratio and
coverage (the fraction of the true volume inside the estimate) from vertical
lines through the joint bounding box, stratified in x, y and exact along z;
distances between the solids from area-weighted samples of their surfaces
(exact point-to-triangle distances). Truth-to-estimate is how far the true
surface lies outside the estimated solid (0 where covered; its max is the
one-sided Hausdorff distance from the truth to the estimate: where a hand
planned on the estimate may meet the true object unexpectedly);
estimate-to-truth is how far the estimate's surface lies outside the true
solid (phantom material: where planned contacts may touch air).

Frames and units: every point and mesh here is in W (z up, table z = 0), m.
"""

from __future__ import annotations

import contextlib
import dataclasses as dc
import heapq
import itertools
import math
from typing import NamedTuple

import numpy as np
import trimesh
from scipy.ndimage import binary_dilation, binary_erosion
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError, cKDTree

from coorgrasp_drake.exceptions import InvalidInput
from coorgrasp_drake.models.depth_camera import DepthCloud, project

METHODS = ("carved", "hull")
CUT_FRACTIONS = (0.25, 0.5, 0.75)  # where `best_cut` tries to cut a piece, of its box
_CORNERS = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])


@dc.dataclass(frozen=True)
class EstimateSettings:
    """How `estimate_shape` completes and shapes the view (see the module docstring).

    Attributes:
        method: 'carved' (default) or 'hull'.
        offsets: mirror-plane offsets tried per normal (evenly spaced over the
            cloud's depth along the normal and as much again behind it).
        plane_angle_deg, plane_angle_step_deg: the mirror normals tried: the
            horizontal view direction turned about world z by up to this much
            either way, in these steps (degrees; 0: the view direction only).
        search_points: at most this many visible points score each plane.
        depth_tolerance: a mirrored or table point contradicts the view when
            at least this much nearer than the measured depth, m (a mirrored
            point carries its own noise: 3 sqrt(2) sigma at 1 mm).
        carve_tolerance: a voxel centre is seen empty when at least this much
            nearer than the measured depth, m (2 sigma at 1 mm).
        mask_dilation: pixels added around the silhouette before a point is
            said to project past the object (pixel quantization).
        table_points: add the hidden table points (step 3).
        voxel: carving voxel edge, m (raised so H holds at most `max_voxels`).
        max_voxels: voxels in H's bounding box at most.
        max_pieces: convex pieces at most ('carved').
        min_fill: a piece is not cut further once its voxels fill this
            fraction of its hull.
        min_piece_voxels: smaller pieces are dropped (specks left by noise).
    """

    method: str = "carved"
    offsets: int = 41
    plane_angle_deg: float = 45.0
    plane_angle_step_deg: float = 5.0
    search_points: int = 600
    depth_tolerance: float = 0.004
    carve_tolerance: float = 0.002
    mask_dilation: int = 1
    table_points: bool = True
    voxel: float = 0.002
    max_voxels: int = 200_000
    max_pieces: int = 12
    min_fill: float = 0.9
    min_piece_voxels: int = 8

    def __post_init__(self):
        if self.method not in METHODS:
            raise InvalidInput(f"estimate 'method' {self.method!r} is unknown; use one of "
                               f"{', '.join(METHODS)}")
        for name, least in (("offsets", 1), ("search_points", 4), ("max_voxels", 1000),
                            ("max_pieces", 1), ("min_piece_voxels", 1), ("mask_dilation", 0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) \
                    or value < least:
                raise InvalidInput(f"estimate '{name}' must be an integer >= {least}, got "
                                   f"{value!r}")
        for name in ("plane_angle_deg", "plane_angle_step_deg", "depth_tolerance",
                     "carve_tolerance"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise InvalidInput(f"estimate '{name}' must be finite and >= 0, got {value!r}")
        if not (isinstance(self.voxel, int | float) and 1e-5 <= self.voxel <= 0.05):
            raise InvalidInput(f"estimate 'voxel' must be in [1e-5, 0.05] m, got "
                               f"{self.voxel!r}")
        if not 0.0 < self.min_fill <= 1.0:
            raise InvalidInput(f"estimate 'min_fill' must be in (0, 1], got {self.min_fill!r}")

    def to_json(self) -> dict:
        return dc.asdict(self)


@dc.dataclass(frozen=True)
class ShapeQuality:
    """How well an estimate matches the true object (lengths m; module docstring).

    Attributes:
        iou: volume of intersection / volume of union.
        volume_ratio: estimated volume / true volume.
        coverage: fraction of the true volume inside the estimate.
        truth_to_estimate_mean, truth_to_estimate_p95, truth_to_estimate_max:
            distance of the true surface from the estimated solid (0 inside it);
            the max is the one-sided Hausdorff distance.
        estimate_to_truth_mean, estimate_to_truth_p95, estimate_to_truth_max:
            distance of the estimate's surface from the true solid.
        samples: vertical lines the volumes were measured on (`solid_volumes`).
    """

    iou: float
    volume_ratio: float
    coverage: float
    truth_to_estimate_mean: float
    truth_to_estimate_p95: float
    truth_to_estimate_max: float
    estimate_to_truth_mean: float
    estimate_to_truth_p95: float
    estimate_to_truth_max: float
    samples: int

    def to_json(self) -> dict:
        return {k: float(v) if k != "samples" else int(v) for k, v in dc.asdict(self).items()}


@dc.dataclass(frozen=True, eq=False)
class EstimatedShape:
    """A shape estimated from one view, in W (m).

    Attributes:
        pieces_W: its convex pieces (closed hulls; their union is the solid).
        mesh_W: the pieces' surfaces in one mesh (for display; shared faces kept).
        hull_W: the symmetric hull H (step 4 of the module docstring).
        method: how it was made, in words, with the settings.
        plane_point_W, plane_normal_W: the mirror plane.
        contradictions: fraction of the mirrored points the view contradicts at
            the chosen plane (they are dropped).
        counts: visible, mirrored and table points in H; voxels kept and
            pieces ('carved').
        quality: filled in by `with_quality` when the truth is known.
    """

    pieces_W: tuple[trimesh.Trimesh, ...]
    mesh_W: trimesh.Trimesh
    hull_W: trimesh.Trimesh
    method: str
    plane_point_W: np.ndarray
    plane_normal_W: np.ndarray
    contradictions: float
    counts: dict
    quality: ShapeQuality | None = None

    def with_quality(self, quality: ShapeQuality | None) -> EstimatedShape:
        return dc.replace(self, quality=quality)

    def piece_vertices(self) -> list[np.ndarray]:
        """Vertices (n, 3) of each convex piece, W."""
        return [np.asarray(p.vertices) for p in self.pieces_W]


# -- what the view rules out ----------------------------------------------------------------
@dc.dataclass(frozen=True, eq=False)
class ViewEvidence:
    """What one depth view says about where the object is not (built by `view_evidence`).

    Attributes:
        cloud: the view.
        near: (height, width) object pixels dilated by `mask_dilation`.
        depth: (height, width) measured depth, m (inf off the object).
        cut: the silhouette touches the image border (the object may extend
            beyond the image, so points projecting outside it are unknown).
    """

    cloud: DepthCloud
    near: np.ndarray
    depth: np.ndarray
    cut: bool


def view_evidence(cloud: DepthCloud, settings: EstimateSettings) -> ViewEvidence:
    """The `ViewEvidence` of a depth view under `settings`."""
    mask = cloud.mask()
    near = binary_dilation(mask, iterations=settings.mask_dilation) \
        if settings.mask_dilation else mask
    cut = bool(mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())
    return ViewEvidence(cloud, near, cloud.depth_image(), cut)


def seen_free(evidence: ViewEvidence, p_WP: np.ndarray, tolerance: float) -> np.ndarray:
    """(n,) True where a point p_WP (n, 3) lies where the camera saw no object.

    That is: it projects onto a pixel that sees past the object (not within
    `mask_dilation` pixels of the silhouette) or lies in front of the measured
    depth by more than `tolerance` (m), or it projects outside the image while
    the silhouette lies wholly inside it. Points behind the measured surface
    are unknown (False).
    """
    config = evidence.cloud.config
    uv, z = project(evidence.cloud.X_WC, config, p_WP)
    inside = (z > 0) & np.all(np.isfinite(uv), axis=1)
    inside &= (uv[:, 0] >= 0) & (uv[:, 0] < config.width) & (uv[:, 1] >= 0) \
        & (uv[:, 1] < config.height)
    free = np.full(len(z), not evidence.cut)
    u, v = np.floor(uv[inside]).astype(int).T
    free[inside] = ~evidence.near[v, u] | (z[inside] < evidence.depth[v, u] - tolerance)
    return free


# -- the mirror plane -----------------------------------------------------------------------
def horizontal_direction(view_direction_W) -> np.ndarray:
    """(3,) unit horizontal part of a view direction (W).

    Raises:
        InvalidInput: the direction is vertical or not 3 finite numbers.
    """
    d = np.asarray(view_direction_W, float).reshape(-1)
    if d.shape != (3,) or not np.all(np.isfinite(d)):
        raise InvalidInput(f"'view_direction_W' must be 3 finite numbers, got {d.tolist()}")
    h = np.array([d[0], d[1], 0.0])
    if np.linalg.norm(h) <= 1e-9 * max(float(np.linalg.norm(d)), 1e-300):
        raise InvalidInput("'view_direction_W' is vertical: the mirror plane (normal to its "
                           "horizontal part) is undefined; view from an elevation below 90")
    return h / np.linalg.norm(h)


def mirror(points_W: np.ndarray, plane_point_W: np.ndarray, normal_W: np.ndarray
           ) -> np.ndarray:
    """(n, 3) points reflected about the plane through plane_point_W with unit normal_W."""
    signed = (points_W - plane_point_W) @ normal_W
    return points_W - 2.0 * signed[:, None] * normal_W


def mirror_offsets(points_W: np.ndarray, normal_W: np.ndarray, count: int) -> np.ndarray:
    """Offsets s (m, along the normal from the centroid) of the candidate mirror planes."""
    along = (points_W - points_W.mean(axis=0)) @ normal_W
    low, high = float(along.min()), float(along.max())
    return np.linspace(low, high + (high - low), count) if count > 1 else np.zeros(1)


def plane_normals(v: np.ndarray, settings: EstimateSettings) -> np.ndarray:
    """(k, 3) candidate mirror normals: v turned about world z by 0, +-step, ... up to
    +-`plane_angle_deg` (smallest turns first)."""
    step, limit = settings.plane_angle_step_deg, settings.plane_angle_deg
    count = int(math.floor(limit / step + 1e-9)) if step > 0 else 0
    angles = [0.0] + [sign * k * step for k in range(1, count + 1) for sign in (1, -1)]
    c, s = np.cos(np.radians(angles)), np.sin(np.radians(angles))
    return np.column_stack([c * v[0] - s * v[1], s * v[0] + c * v[1], np.zeros(len(c))])


def choose_plane(evidence: ViewEvidence, points_W: np.ndarray, v: np.ndarray,
                 settings: EstimateSettings) -> tuple[np.ndarray, np.ndarray, float]:
    """(plane point, unit normal, contradicted fraction) of the mirror plane the view
    contradicts least (module docstring, step 2): over `plane_normals` and, per normal,
    `offsets` offsets; ties go to the smallest turn and the middle offset. Planes are
    scored on at most `search_points` of the points (every k-th)."""
    centroid = points_W.mean(axis=0)
    sample = points_W[::max(1, -(-len(points_W) // settings.search_points))]
    best = (np.inf, centroid, v)
    for n in plane_normals(v, settings):
        offsets = mirror_offsets(points_W, n, settings.offsets)
        scores = np.array([seen_free(evidence, mirror(sample, centroid + s * n, n),
                                     settings.depth_tolerance).mean() for s in offsets])
        if scores.min() < best[0] - 1e-12:
            ties = np.flatnonzero(scores <= scores.min() + 1e-12)
            best = (float(scores.min()),
                    centroid + 0.5 * (offsets[ties[0]] + offsets[ties[-1]]) * n, n)
    plane, n = best[1], best[2]
    contradicted = seen_free(evidence, mirror(points_W, plane, n), settings.depth_tolerance)
    return plane, n, float(contradicted.mean())


def _on_table(points_W: np.ndarray) -> np.ndarray:
    dropped = np.array(points_W, float)
    dropped[:, 2] = 0.0
    return dropped


def convex_hull(points_W: np.ndarray) -> trimesh.Trimesh:
    """The convex hull of points (W, m), checked to hold volume.

    Raises:
        InvalidInput: the points are flat or collinear (no volume).
    """
    try:
        hull = trimesh.convex.convex_hull(np.asarray(points_W, float))
    except Exception as error:  # qhull raises on flat input
        raise InvalidInput(f"the estimate's points span no volume ({error}); the view holds "
                           "too few object pixels") from None
    if not hull.volume > 0:
        raise InvalidInput("the estimate's points span no volume; the view holds too few "
                           "object pixels")
    return hull


# -- carving ------------------------------------------------------------------------------
@dc.dataclass(frozen=True, eq=False)
class VoxelSet:
    """Occupied voxels of a grid in frame G (R_WG, origin p_WG0 at the grid's low corner).

    Attributes:
        occupied: (nx, ny, nz) bool.
        R_WG: (3, 3) the grid axes in W (x along the mirror normal, z up).
        p_WG0: (3,) the low corner of voxel (0, 0, 0) in W, m.
        edge: voxel edge, m.
    """

    occupied: np.ndarray
    R_WG: np.ndarray
    p_WG0: np.ndarray
    edge: float

    def centres_G(self, index: np.ndarray) -> np.ndarray:
        """(n, 3) centres of voxels (n, 3) in G relative to the low corner, m."""
        return (np.asarray(index, float) + 0.5) * self.edge

    def to_W(self, p_G: np.ndarray) -> np.ndarray:
        return self.p_WG0 + np.asarray(p_G, float) @ self.R_WG.T


def grid_frame(normal_W: np.ndarray) -> np.ndarray:
    """R_WG: x along the (horizontal) mirror normal, z world up, y = z x x."""
    x = np.array([normal_W[0], normal_W[1], 0.0]) / math.hypot(normal_W[0], normal_W[1])
    z = np.array([0.0, 0.0, 1.0])
    return np.column_stack([x, np.cross(z, x), z])


def carve(hull_W: trimesh.Trimesh, evidence: ViewEvidence, normal_W: np.ndarray,
          settings: EstimateSettings) -> VoxelSet:
    """The voxels of H whose centres the view did not see empty (module docstring).

    Inside H is exact per voxel column (`column_intervals` along the grid's z).
    """
    R_WG = grid_frame(normal_W)
    V_G = np.asarray(hull_W.vertices) @ R_WG
    low, high = V_G.min(axis=0), V_G.max(axis=0)
    edge = float(settings.voxel)
    extent = np.maximum(high - low, edge)
    if np.prod(np.ceil(extent / edge)) > settings.max_voxels:
        edge = float((np.prod(extent) / settings.max_voxels) ** (1.0 / 3.0)) * 1.01
    shape = np.maximum(np.ceil(extent / edge).astype(int), 1)
    voxels = VoxelSet(np.zeros(shape, bool), R_WG, R_WG @ low, edge)
    planes_G = planes_in(hull_planes(V_G - low), np.eye(3))  # H in G, from the low corner
    i, j = np.indices(shape[:2]).reshape(2, -1)
    z_low, z_high = column_intervals([planes_G], (np.column_stack([i, j]) + 0.5) * edge)
    k = (np.arange(shape[2]) + 0.5) * edge
    inside = (k[None, :] >= z_low) & (k[None, :] <= z_high)  # (columns, nz)
    index = np.argwhere(inside.reshape(shape))
    free = seen_free(evidence, voxels.to_W(voxels.centres_G(index)), settings.carve_tolerance)
    kept = index[~free]
    voxels.occupied[kept[:, 0], kept[:, 1], kept[:, 2]] = True
    return voxels


class VoxelPiece(NamedTuple):
    """The occupied voxels of a box of grid indices [low, high) and their hull.

    Attributes:
        low, high: (3,) the box, tightened to its occupied voxels.
        count: occupied voxels in it.
        vertices_G: (n, 3) vertices of the hull of their corners, in G from the
            grid's low corner, m.
        volume: that hull's volume, m^3.
        centre_G: (3,) the mean of their centres (inside the hull and H).
    """

    low: np.ndarray
    high: np.ndarray
    count: int
    vertices_G: np.ndarray
    volume: float
    centre_G: np.ndarray


def voxel_piece(voxels: VoxelSet, low: np.ndarray, high: np.ndarray) -> VoxelPiece | None:
    """The `VoxelPiece` of the box [low, high), or None if it holds no occupied voxel.

    Only the voxels on the box's occupied boundary (6-neighbour erosion) can be
    hull vertices, so only they are hulled.
    """
    box = voxels.occupied[low[0]:high[0], low[1]:high[1], low[2]:high[2]]
    found, origin = np.argwhere(box), low
    if len(found) == 0:
        return None
    low, high = origin + found.min(axis=0), origin + found.max(axis=0) + 1
    box = voxels.occupied[low[0]:high[0], low[1]:high[1], low[2]:high[2]]
    centres = voxels.centres_G(np.argwhere(box & ~binary_erosion(box, border_value=0)) + low)
    with contextlib.suppress(QhullError, ValueError):  # flat or tiny: keep every centre
        centres = centres[ConvexHull(centres).vertices]
    corners = (centres[:, None, :] + voxels.edge * _CORNERS[None]).reshape(-1, 3)
    hull = ConvexHull(corners)
    return VoxelPiece(low, high, int(len(found)), corners[hull.vertices], float(hull.volume),
                      voxels.centres_G(found + origin).mean(axis=0))


def best_cut(voxels: VoxelSet, piece: VoxelPiece, fractions: tuple[float, ...]
             ) -> tuple[VoxelPiece, VoxelPiece] | None:
    """The two halves of the cut of `piece` across a grid axis, at `fractions` of its box,
    whose hulls hold the least volume; None if no cut leaves voxels on both sides."""
    best, best_volume = None, np.inf
    for axis in range(3):
        size = piece.high[axis] - piece.low[axis]
        cuts = {piece.low[axis] + max(1, min(size - 1, round(f * size))) for f in fractions}
        for at in sorted(cuts) if size > 1 else ():
            left_high, right_low = piece.high.copy(), piece.low.copy()
            left_high[axis], right_low[axis] = at, at
            left = voxel_piece(voxels, piece.low, left_high)
            right = voxel_piece(voxels, right_low, piece.high)
            if left is not None and right is not None \
                    and left.volume + right.volume < best_volume:
                best, best_volume = (left, right), left.volume + right.volume
    return best


def split_pieces(voxels: VoxelSet, settings: EstimateSettings) -> list[VoxelPiece]:
    """The convex pieces of the occupied voxels (module docstring): the piece whose hull
    holds the most empty volume is cut (`best_cut`) until every piece fills `min_fill`
    of its hull or there are `max_pieces`; pieces under `min_piece_voxels` are dropped
    (the largest is always kept)."""
    cell = voxels.edge ** 3
    start = voxel_piece(voxels, np.zeros(3, int), np.array(voxels.occupied.shape))
    if start is None:
        return []
    done: list[VoxelPiece] = []
    queue: list[tuple[float, int, int, VoxelPiece]] = []
    pushed = itertools.count()  # breaks the ties the first two keys leave: never a piece

    def push(piece: VoxelPiece) -> None:
        if piece.count * cell >= settings.min_fill * piece.volume:
            done.append(piece)
        else:
            heapq.heappush(queue, (piece.count * cell - piece.volume, len(queue) + len(done),
                                   next(pushed), piece))

    push(start)
    while queue and len(done) + len(queue) < settings.max_pieces:
        piece = heapq.heappop(queue)[-1]
        halves = best_cut(voxels, piece, CUT_FRACTIONS)
        if halves is None:
            done.append(piece)
            continue
        for half in halves:
            push(half)
    pieces = done + [entry[-1] for entry in queue]
    return [p for p in pieces if p.count >= settings.min_piece_voxels] \
        or [max(pieces, key=lambda p: p.count)]


def clip_to(piece: VoxelPiece, planes_G: np.ndarray) -> np.ndarray:
    """Vertices (n, 3) in G of the piece's hull cut by the halfspaces planes_G (H): the
    voxel corners stick out of H by up to half a voxel. Unclipped if the cut fails."""
    own = hull_planes(piece.vertices_G)
    halfspaces = np.vstack([own, planes_G])
    if np.max(halfspaces[:, :3] @ piece.centre_G + halfspaces[:, 3]) >= 0:
        return piece.vertices_G  # the centre is not strictly inside both
    try:
        cut = HalfspaceIntersection(halfspaces, piece.centre_G).intersections
        return cut[ConvexHull(cut).vertices]
    except (QhullError, ValueError):
        return piece.vertices_G


# -- the estimate -----------------------------------------------------------------------
def symmetric_hull(P: np.ndarray, v: np.ndarray, evidence: ViewEvidence | None,
                   settings: EstimateSettings) -> tuple[trimesh.Trimesh, dict]:
    """(H, facts) of the visible points P (module docstring, steps 2-4); facts hold the
    plane point and normal, the contradicted fraction and the point counts."""
    if evidence is None:
        plane, n, contradicted = P.mean(axis=0), v, 0.0
        M, T = mirror(P, plane, n), np.zeros((0, 3))
    else:
        plane, n, contradicted = choose_plane(evidence, P, v, settings)
        M = mirror(P, plane, n)
        M = M[~seen_free(evidence, M, settings.depth_tolerance)]
        T = _on_table(np.vstack([P, M])) if settings.table_points else np.zeros((0, 3))
        T = T[~seen_free(evidence, T, settings.depth_tolerance)]
    facts = {"plane": plane, "normal": n, "contradicted": contradicted,
             "counts": {"visible": len(P), "mirrored": len(M), "table": len(T)}}
    return convex_hull(np.vstack([P, M, T])), facts


def estimate_shape(points_W, view_direction_W, cloud: DepthCloud | None = None,
                   settings: EstimateSettings | None = None) -> EstimatedShape:
    """The estimated shape of an object from its visible points (W, m; module docstring).

    `view_direction_W` is where the camera looks (any length; its horizontal
    part is the first mirror normal). With `cloud` (the view the points came
    from) the mirror plane is searched, contradicted points are dropped and
    'carved' carves; without it the plane goes through the points' centroid
    normal to the view, no point is dropped, no table point is added (which
    are hidden is unknown) and the estimate is the hull.

    Raises:
        InvalidInput: fewer than 4 finite points, flat points, or a vertical
            view direction.
    """
    settings = settings or EstimateSettings()
    P = np.asarray(points_W, float).reshape(-1, 3)
    if len(P) < 4 or not np.all(np.isfinite(P)):
        raise InvalidInput(f"'points_W' must be at least 4 finite points (n, 3), got {len(P)} "
                           "points; move the camera nearer or raise its resolution")
    P = np.column_stack([P[:, :2], np.maximum(P[:, 2], 0.0)])
    v = horizontal_direction(view_direction_W)
    evidence = view_evidence(cloud, settings) if cloud is not None else None
    hull, facts = symmetric_hull(P, v, evidence, settings)
    counts = dict(facts["counts"])
    if settings.method == "carved" and evidence is not None:
        voxels = carve(hull, evidence, facts["normal"], settings)
        planes_G = planes_in(hull_planes(hull.vertices), voxels.R_WG, voxels.p_WG0)
        pieces = tuple(convex_hull(voxels.to_W(clip_to(p, planes_G)))
                       for p in split_pieces(voxels, settings)) or (hull,)
        counts.update(voxels=int(voxels.occupied.sum()), voxel_edge=voxels.edge)
        words = (f"carved: the symmetric hull minus the space the camera saw empty, "
                 f"voxelised ({1e3 * voxels.edge:.2f} mm) and cut into {len(pieces)} convex "
                 "pieces")
    else:
        pieces = (hull,)
        words = "hull: the convex hull of the visible, mirrored and hidden table points"
    counts["pieces"] = len(pieces)
    return EstimatedShape(
        pieces_W=pieces, mesh_W=trimesh.util.concatenate(list(pieces)), hull_W=hull,
        method=f"{words}; mirror plane searched (Bohg et al. 2011); settings "
               f"{settings.to_json()}",
        plane_point_W=facts["plane"], plane_normal_W=facts["normal"],
        contradictions=facts["contradicted"], counts=counts)


# -- convex pieces as halfspaces -----------------------------------------------------------
def hull_planes(vertices: np.ndarray) -> np.ndarray:
    """(F, 4) the distinct facet planes [n d] of the hull of vertices (n.x + d <= 0 inside;
    coplanar triangles give one plane)."""
    equations = ConvexHull(np.asarray(vertices, float)).equations
    return np.unique(np.round(equations, 12), axis=0)


def planes_in(planes: np.ndarray, R_AB: np.ndarray, p_AB0: np.ndarray | None = None
              ) -> np.ndarray:
    """Planes [n d] given in frame A, re-expressed for points x_B with x_A = p_AB0 + R_AB x_B."""
    p = np.zeros(3) if p_AB0 is None else np.asarray(p_AB0, float)
    return np.column_stack([planes[:, :3] @ R_AB, planes[:, :3] @ p + planes[:, 3]])


def column_intervals(pieces_planes: list[np.ndarray], xy: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """(low, high), each (n, k): the z-interval of each vertical line (x, y) = xy (n, 2) in
    each of k convex pieces (planes [n d]); empty where low > high (low inf, high -inf)."""
    xy = np.asarray(xy, float).reshape(-1, 2)
    low = np.full((len(xy), len(pieces_planes)), -np.inf)
    high = np.full((len(xy), len(pieces_planes)), np.inf)
    for k, planes in enumerate(pieces_planes):
        rest = -(xy @ planes[:, :2].T + planes[:, 3])  # n_z z <= rest, (n, F)
        nz = planes[:, 2]
        up, down, flat = nz > 1e-12, nz < -1e-12, np.abs(nz) <= 1e-12
        if up.any():
            high[:, k] = (rest[:, up] / nz[up]).min(axis=1)
        if down.any():
            low[:, k] = (rest[:, down] / nz[down]).max(axis=1)
        if flat.any():
            outside = (rest[:, flat] < 0).any(axis=1)
            low[outside, k], high[outside, k] = np.inf, -np.inf
    empty = low > high
    low[empty], high[empty] = np.inf, -np.inf
    return low, high


def union_length(low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """(n,) total length of the union of k intervals per row (low, high (n, k); empty
    intervals have low > high)."""
    order = np.argsort(low, axis=1)
    lo, hi = np.take_along_axis(low, order, 1), np.take_along_axis(high, order, 1)
    reach = np.maximum.accumulate(hi, axis=1)
    before = np.concatenate([np.full((len(lo), 1), -np.inf), reach[:, :-1]], axis=1)
    return np.where(hi > lo, np.maximum(hi - np.maximum(lo, before), 0.0), 0.0).sum(axis=1)


def inside_pieces(pieces: list[np.ndarray], p_WQ: np.ndarray) -> np.ndarray:
    """(n,) True where a point lies in at least one convex piece (vertices (m, 3) each);
    each piece's planes test only the points in its bounding box."""
    p_WQ = np.asarray(p_WQ, float).reshape(-1, 3)
    inside = np.zeros(len(p_WQ), bool)
    for piece in pieces:
        piece = np.asarray(piece, float)
        box = np.all((p_WQ >= piece.min(axis=0)) & (p_WQ <= piece.max(axis=0)), axis=1)
        box &= ~inside
        if not box.any():
            continue
        planes = hull_planes(piece)
        candidates = np.flatnonzero(box)
        for start in range(0, len(planes), 64):
            chunk = planes[start:start + 64]
            keep = np.all(p_WQ[candidates] @ chunk[:, :3].T + chunk[:, 3] <= 1e-12, axis=1)
            candidates = candidates[keep]
        inside[candidates] = True
    return inside


def solid_volumes(pieces_A: list[np.ndarray], pieces_B: list[np.ndarray],
                  rng: np.random.Generator, columns: int) -> tuple[float, float, float]:
    """(V_A, V_B, V_{A and B}) of two unions of convex pieces, m^3.

    About `columns` vertical lines, one at a random point of each cell of a
    square grid over the joint bounding box (stratified Monte Carlo in x, y),
    each measured exactly along z (`column_intervals`, `union_length`).
    """
    every = np.vstack([*pieces_A, *pieces_B])
    low, high = every.min(axis=0)[:2], every.max(axis=0)[:2]
    side = max(1, math.ceil(math.sqrt(columns)))
    cells = np.indices((side, side)).reshape(2, -1).T
    xy = low + (high - low) * (cells + rng.random(cells.shape)) / side
    a = column_intervals([hull_planes(p) for p in pieces_A], xy)
    b = column_intervals([hull_planes(p) for p in pieces_B], xy)
    length_A, length_B = union_length(*a), union_length(*b)
    length_AB = length_A + length_B - union_length(np.hstack([a[0], b[0]]),
                                                   np.hstack([a[1], b[1]]))
    cell_area = float(np.prod(high - low)) / len(xy)
    return (float(length_A.sum() * cell_area), float(length_B.sum() * cell_area),
            float(length_AB.sum() * cell_area))


# -- quality against the truth -------------------------------------------------------------
def point_mesh_distance(p_WQ: np.ndarray, mesh: trimesh.Trimesh, chunk: int = 1 << 21
                        ) -> np.ndarray:
    """(n,) exact unsigned distance of points (n, 3) to a mesh's surface, m.

    For each point only the triangles whose bounding sphere comes nearer than
    the point's nearest vertex are tested (no other can hold the closest
    point); a tested pair takes the distance to the triangle's plane where the
    point projects inside the triangle, else to the nearest of its edges.
    """
    tri = np.asarray(mesh.triangles, float)  # (F, 3, 3)
    p = np.asarray(p_WQ, float).reshape(-1, 3)
    centre = tri.mean(axis=1)
    radius = np.linalg.norm(tri - centre[:, None], axis=2).max(axis=1)
    upper = cKDTree(np.asarray(mesh.vertices, float)).query(p)[0]
    out = upper.copy()
    step = max(1, chunk // len(tri))
    for start in range(0, len(p), step):
        q = p[start:start + step]
        gap2 = (np.einsum("ij,ij->i", q, q)[:, None] - 2.0 * q @ centre.T
                + np.einsum("ij,ij->i", centre, centre))
        near = np.sqrt(np.maximum(gap2, 0.0)) - radius <= upper[start:start + step, None] \
            + 1e-12
        rows, faces = np.nonzero(near)
        np.minimum.at(out, start + rows, _point_triangle_distance(q[rows], tri[faces]))
    return out


def _point_triangle_distance(q: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """(k,) distance of points q (k, 3) to triangles tri (k, 3, 3), pairwise, m."""
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(n, axis=1)
    n /= np.where(area2 > 0, area2, 1.0)[:, None]
    inside = area2 > 0
    best = np.full(len(q), np.inf)
    for k in range(3):
        a, e = tri[:, k], tri[:, (k + 1) % 3] - tri[:, k]
        qa = q - a
        inside &= np.einsum("ij,ij->i", np.cross(n, e), qa) >= 0
        ee = np.einsum("ij,ij->i", e, e)
        t = np.clip(np.einsum("ij,ij->i", qa, e) / np.where(ee > 0, ee, 1.0), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(qa - t[:, None] * e, axis=1))
    plane = np.abs(np.einsum("ij,ij->i", q - tri[:, 0], n))
    return np.where(inside, plane, best)


def distance_to_solid(p_WQ: np.ndarray, pieces: list[np.ndarray]) -> np.ndarray:
    """(n,) distance of points to the union of convex pieces (0 inside), m."""
    p_WQ = np.asarray(p_WQ, float).reshape(-1, 3)
    out = np.zeros(len(p_WQ))
    outside = ~inside_pieces(pieces, p_WQ)
    if outside.any():
        surfaces = trimesh.util.concatenate([trimesh.convex.convex_hull(p) for p in pieces])
        out[outside] = point_mesh_distance(p_WQ[outside], surfaces)
    return out


def union_surface_samples(pieces: list[np.ndarray], count: int, rng: np.random.Generator
                          ) -> np.ndarray:
    """About `count` points uniform by area on the surface of the union of convex pieces:
    samples on every piece's hull that lie inside no other piece."""
    hulls = [trimesh.convex.convex_hull(p) for p in pieces]
    total = sum(h.area for h in hulls)
    out = []
    for k, hull in enumerate(hulls):
        points = surface_samples(hull, max(1, round(count * hull.area / total)), rng)
        others = [p for j, p in enumerate(pieces) if j != k]
        out.append(points[~inside_pieces(others, points)] if others else points)
    return np.vstack(out)


def shape_quality(estimate_pieces_W: list[np.ndarray], truth_pieces_W: list[np.ndarray],
                  rng: np.random.Generator, columns: int = 20_000,
                  surface_samples_count: int = 2000) -> ShapeQuality:
    """IoU, volume ratio, coverage and solid distances of an estimate (module docstring).

    Args:
        estimate_pieces_W, truth_pieces_W: vertices (n, 3) of each convex piece
            of the estimate and of the true object (their union is the solid;
            each union's surface is sampled by `union_surface_samples`).
        rng: draws the volume columns and surface samples.
        columns: vertical lines for the volumes (`solid_volumes`).
        surface_samples_count: points sampled on each surface.

    Raises:
        InvalidInput: the true object has no volume on the sampled lines.
    """
    V_E, V_T, V_ET = solid_volumes(estimate_pieces_W, truth_pieces_W, rng, columns)
    if not V_T > 0:
        raise InvalidInput("shape_quality: the true object has no volume on the sampled "
                           "lines; raise 'columns'")
    t2e = distance_to_solid(union_surface_samples(truth_pieces_W, surface_samples_count, rng),
                            estimate_pieces_W)
    e2t = distance_to_solid(union_surface_samples(estimate_pieces_W, surface_samples_count,
                                                  rng), truth_pieces_W)
    return ShapeQuality(
        iou=V_ET / (V_E + V_T - V_ET), volume_ratio=V_E / V_T, coverage=V_ET / V_T,
        truth_to_estimate_mean=float(t2e.mean()),
        truth_to_estimate_p95=float(np.percentile(t2e, 95)),
        truth_to_estimate_max=float(t2e.max()),
        estimate_to_truth_mean=float(e2t.mean()),
        estimate_to_truth_p95=float(np.percentile(e2t, 95)),
        estimate_to_truth_max=float(e2t.max()), samples=int(columns))


def surface_samples(mesh: trimesh.Trimesh, count: int, rng: np.random.Generator
                    ) -> np.ndarray:
    """(count, 3) points uniform by area on a mesh's surface, drawn from `rng`."""
    areas = np.asarray(mesh.area_faces, float)
    faces = rng.choice(len(areas), size=count, p=areas / areas.sum())
    r = rng.random((count, 2))
    flip = r.sum(axis=1) > 1
    r[flip] = 1 - r[flip]
    tri = np.asarray(mesh.triangles)[faces]
    return tri[:, 0] + r[:, :1] * (tri[:, 1] - tri[:, 0]) + r[:, 1:] * (tri[:, 2] - tri[:, 0])
