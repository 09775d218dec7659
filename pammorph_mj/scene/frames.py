"""3-D scene descriptions: per-time poses, meshes and polylines, and static geometry."""

from __future__ import annotations
import dataclasses
import numpy as np


@dataclasses.dataclass
class SceneFrame:
    """Poses and meshes of the 3-D scene at one time.

    Attributes:
      time_s: simulated time.
      transforms: entity path -> (translation[3], quaternion xyzw[4]).
      meshes: entity path -> (vertices[nv,3], triangles[nt,3]); vertices in world frame.
      lines: entity path -> list of polylines (each [n,3]), e.g. tendons or springs.
      radii: entity path -> radius for ``lines`` entries (optional).
    """

    time_s: float
    transforms: dict[str, tuple[np.ndarray, np.ndarray]] = dataclasses.field(default_factory=dict)
    meshes: dict[str, tuple[np.ndarray, np.ndarray]] = dataclasses.field(default_factory=dict)
    lines: dict[str, list[np.ndarray]] = dataclasses.field(default_factory=dict)
    radii: dict[str, float] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class Scene:
    """A 3-D scene: static geometry logged once, then frames on the ``sim_time`` timeline.

    Attributes:
      static_meshes: entity path -> (vertices, triangles) logged once, e.g. a frame.
      frames: the time-varying part.
    """

    static_meshes: dict[str, tuple[np.ndarray, np.ndarray]] = dataclasses.field(default_factory=dict)
    frames: list[SceneFrame] = dataclasses.field(default_factory=list)
