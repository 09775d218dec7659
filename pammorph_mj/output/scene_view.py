"""How a :class:`~pammorph_mj.scene.frames.Scene` is shown: part colours by role, the skin coloured by
its out-of-plane deflection, and a camera that frames the whole apparatus.

Pure numpy; :mod:`pammorph_mj.output.blueprints` logs and lays these out with rerun.

* Roles: every entity of a scene is named after its part (``xf_leg_a/bar``, ``pams``,
  ``skin/fmc``, ``skin/ribs``, ``frame/guide_rod``); :func:`role` reads the role from the name
  (last path component first) and :data:`ROLE_COLOURS` gives each a colour, so the same part has
  the same colour in every experiment.
* Deflection: a frame mesh of the skin whose vertices move out of plane (z) over the timeline is
  coloured per vertex by ``z - z(first frame)`` on one colour scale for the whole timeline
  (:func:`deflection_colours`); :func:`colour_bar` is its legend, drawn beside the apparatus.
* Camera: :func:`bounding_box` covers every part over every frame (static meshes posed by each
  frame's transforms), and :func:`camera` places an orbital eye looking at its centre from the
  front-right and above, far enough that the box fits the narrower field of view.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from pammorph_mj.scene.frames import Scene

UP = (0.0, 0.0, 1.0)        # every MJCF model of the project has gravity along -z
#: (role, name fragments, RGB): the first role one of whose fragments is in a path component.
ROLES = (
    ("pressure", ("pressure",), (226, 120, 120)),
    ("stringer", ("stringer",), (60, 60, 60)),
    ("rib", ("rib",), (40, 90, 170)),
    ("skin", ("skin", "fmc"), (242, 160, 90)),
    ("pam", ("pam",), (200, 40, 45)),
    ("spring", ("spring",), (50, 150, 80)),
    ("leg", ("leg",), (70, 100, 140)),
    ("carrier", ("carrier", "slider", "plate"), (120, 120, 128)),
    ("cap", ("cap",), (60, 60, 72)),
    ("frame", ("frame", "rail", "fixture", "rod", "base", "guide"), (165, 165, 170)),
)
OTHER_COLOUR = (140, 140, 150)
ROLE_COLOURS = {name: rgb for name, _, rgb in ROLES}
#: Default radius [m] of a polyline role when the scene gives none.
LINE_RADII_M = {"rib": 0.0015, "pressure": 0.0003, "stringer": 0.0008}
#: Viridis, sampled at 9 points (matplotlib's map, public domain), for the deflection scale.
_VIRIDIS = np.array([[68, 1, 84], [71, 44, 122], [59, 81, 139], [44, 113, 142], [33, 144, 141],
                     [39, 173, 129], [92, 200, 99], [170, 220, 50], [253, 231, 37]], dtype=float)
FOV_Y_RAD = math.radians(55.0)   # rerun's default vertical field of view
EYE_DIRECTION = np.array([0.55, -1.0, 0.75])   # from the target towards the eye: front-right, above


def role(entity: str) -> str:
    """The role of a scene entity from its name: the last path component decides, then parents."""
    parts = [p.lower() for p in entity.strip("/").split("/")]
    for part in reversed(parts):
        for name, frags, _ in ROLES:
            if any(f in part for f in frags):
                return name
    return "other"


def role_colour(entity: str) -> tuple[int, int, int]:
    return ROLE_COLOURS.get(role(entity), OTHER_COLOUR)


def colormap(u) -> np.ndarray:
    """Viridis RGB (uint8, [..., 3]) of values ``u`` in [0, 1] (clipped)."""
    u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0) * (len(_VIRIDIS) - 1)
    i = np.minimum(np.floor(u).astype(int), len(_VIRIDIS) - 2)
    f = (u - i)[..., None]
    return np.round(_VIRIDIS[i] * (1 - f) + _VIRIDIS[i + 1] * f).astype(np.uint8)


def deforming_meshes(scene: Scene) -> dict[str, float]:
    """Skin meshes of the frames that deflect out of plane: entity -> largest |dz| [m] over the
    timeline (relative to the first frame). Meshes that keep z (a flat skin) are not listed."""
    out = {}
    if not scene.frames:
        return out
    first = scene.frames[0].meshes
    for ent, (v0, _) in first.items():
        if role(ent) != "skin":
            continue
        z0 = np.asarray(v0)[:, 2]
        dz = 0.0
        for fr in scene.frames:
            v = fr.meshes.get(ent)
            if v is not None and len(v[0]) == len(z0):
                dz = max(dz, float(np.max(np.abs(np.asarray(v[0])[:, 2] - z0))))
        if dz > 1e-9:
            out[ent] = dz
    return out


def deflection_colours(vertices: np.ndarray, z0: np.ndarray, max_abs_m: float) -> np.ndarray:
    """Vertex colours of the deflection magnitude |z - z0| on [0, max_abs_m]."""
    return colormap(np.abs(np.asarray(vertices)[:, 2] - z0) / max_abs_m)


def _rotate(points: np.ndarray, quat_xyzw) -> np.ndarray:
    x, y, z, w = (float(c) for c in quat_xyzw)
    n = math.sqrt(x * x + y * y + z * z + w * w) or 1.0
    x, y, z, w = x / n, y / n, z / n, w / n
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    return points @ r.T


def _transform_for(entity: str, transforms: dict) -> tuple | None:
    """The transform of the nearest posed ancestor (or the entity itself)."""
    parts = entity.strip("/").split("/")
    for k in range(len(parts), 0, -1):
        key = "/".join(parts[:k])
        if key in transforms:
            return transforms[key]
    return None


def bounding_box(scene: Scene, max_frames: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """(lo[3], hi[3]) of every part at every frame (at most ``max_frames`` evenly picked)."""
    frames = scene.frames
    if len(frames) > max_frames:
        frames = [frames[i] for i in np.linspace(0, len(frames) - 1, max_frames).round().astype(int)]
    pts = []
    for fr in frames or [None]:
        tfs = fr.transforms if fr is not None else {}
        for ent, (v, _) in scene.static_meshes.items():
            v = np.asarray(v, dtype=float)
            tf = _transform_for(ent, tfs)
            pts.append(v if tf is None else _rotate(v, tf[1]) + np.asarray(tf[0], dtype=float))
        if fr is None:
            continue
        for v, _ in fr.meshes.values():
            pts.append(np.asarray(v, dtype=float))
        for strips in fr.lines.values():
            pts += [np.asarray(s, dtype=float).reshape(-1, 3) for s in strips]
    pts = [p for p in pts if p.size]
    if not pts:
        return np.zeros(3), np.zeros(3)
    allp = np.vstack(pts)
    allp = allp[np.all(np.isfinite(allp), axis=1)]
    return allp.min(axis=0), allp.max(axis=0)


@dataclasses.dataclass(frozen=True)
class Camera:
    """An orbital eye: position, the point it looks at, and its up vector (world frame, m)."""

    position: tuple[float, float, float]
    look_target: tuple[float, float, float]
    eye_up: tuple[float, float, float]


def camera(lo, hi, aspect: float = 1.3) -> Camera:
    """An eye on :data:`EYE_DIRECTION` from the box centre that fits the box's bounding sphere in
    the view's narrower field of view (``aspect`` = width / height), with 25 % to spare."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    centre = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-3)
    half = 0.5 * FOV_Y_RAD
    half_narrow = min(half, math.atan(math.tan(half) * min(aspect, 1.0)))
    dist = 1.25 * radius / math.sin(half_narrow)
    d = EYE_DIRECTION / np.linalg.norm(EYE_DIRECTION)
    pos = centre + dist * d
    return Camera(tuple(float(c) for c in pos), tuple(float(c) for c in centre), UP)


def colour_bar(lo, hi, max_abs_m: float, n: int = 9) -> tuple[np.ndarray, np.ndarray, np.ndarray, list]:
    """A vertical colour bar beside the box (``lo``, ``hi``): a strip of quads coloured along the
    scale, and label anchors for its ticks.

    Returns:
      (vertices [2n, 3], triangles [2(n-1), 3], vertex colours [2n, 3], [(xyz, text), ...]).
    """
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    size = hi - lo
    height = max(float(size[2]), 0.5 * float(max(size[0], size[1])))
    x = hi[0] + 0.12 * max(size[0], 1e-3)
    y = 0.5 * (lo[1] + hi[1])
    w = 0.05 * max(size[0], size[1])
    z = lo[2] + np.linspace(0.0, height, n)
    verts = np.array([[x + dx, y, zz] for zz in z for dx in (0.0, w)])
    tris = []
    for k in range(n - 1):
        a = 2 * k
        tris += [[a, a + 1, a + 3], [a, a + 3, a + 2]]
    u = np.repeat(np.linspace(0.0, 1.0, n), 2)
    labels = [((x + 1.6 * w, y, float(z[k])), f"{1e3 * max_abs_m * k / (n - 1):.2f} mm") for k in (0, n // 2, n - 1)]
    labels.append(((x + 0.5 * w, y, float(z[-1]) + 0.12 * height), "out-of-plane deflection"))
    return verts, np.array(tris), colormap(u), labels


#: visual bounds (x0, x1, y0, y1) of the flat colour bar's 2-D view, in its image's pixels
FLAT_BAR_PX = (256, 14)
FLAT_BAR_BOUNDS = (-40.0, 296.0, -8.0, 34.0)


def flat_colour_bar(max_abs_m: float, n_labels: int = 5) -> tuple[np.ndarray, list]:
    """The deflection scale as a flat image ([h, w, 3] uint8, left 0 to right ``max_abs_m``) and
    its tick labels [((x, y) in image pixels, text), ...] under it, for a 2-D view in screen space."""
    w, h = FLAT_BAR_PX
    row = colormap(np.linspace(0.0, 1.0, w))
    image = np.repeat(row[None, :, :], h, axis=0)
    labels = [((w * k / (n_labels - 1), h + 9.0), f"{1e3 * max_abs_m * k / (n_labels - 1):.2f} mm")
              for k in range(n_labels)]
    return image, labels
