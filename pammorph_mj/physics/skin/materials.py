"""The skin's design data: materials, FMC lay-ups, honeycomb cells and skins, from ``skin/*.toml``.

The files carry units in their key names (``modulus_kpa``, ``thickness_mm``); this module is the
edge where they become SI. Every table is read through :func:`pammorph_mj.core.validation.build`, so a
misspelt key is refused by name and a value out of range names the field and its range.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from pammorph_mj.core import overrides, resources
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.physics.skin import laminate as clpt
from pammorph_mj.physics.skin.honeycomb import HoneycombCell
from pammorph_mj.core.validation import build, check_choice, check_range, load_toml

KPA = 1e3
GPA = 1e9
MM = 1e-3


# --- Materials ---------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class _ElastomerRow:
    description: str
    modulus_kpa: float
    poisson: float


@dataclasses.dataclass(frozen=True)
class _FibreRow:
    description: str
    modulus_gpa: float
    poisson: float
    density_kg_m3: float
    areal_mass_g_m2: float
    dry_thickness_mm: float


@dataclasses.dataclass(frozen=True)
class _SolidRow:
    description: str
    modulus_gpa: float
    poisson: float


@dataclasses.dataclass(frozen=True)
class _AdhesiveRow:
    description: str
    modulus_kpa: float
    poisson: float
    first_tear_kpa: float
    first_tear_thick_joint_kpa: float
    joint_thickness_mm: float


@dataclasses.dataclass(frozen=True)
class Isotropic:
    """An isotropic material: elastomer, substructure solid or adhesive (SI).

    Attributes:
      first_tear_pa: lap-shear stress at the first tear (adhesives only, else nan).
      joint_thickness_m: the lap-shear joint thickness that gave ``first_tear_pa`` (adhesives).
    """

    name: str
    modulus_pa: float
    poisson: float
    description: str = ""
    first_tear_pa: float = float("nan")
    first_tear_thick_joint_pa: float = float("nan")
    joint_thickness_m: float = float("nan")

    def __post_init__(self):
        check_range(f"{self.name}.modulus", self.modulus_pa, 1e3, 1e12)
        check_range(f"{self.name}.poisson", self.poisson, 0.0, 0.5)


@dataclasses.dataclass(frozen=True)
class Fibre:
    """Reinforcing fibre, taken isotropic (the thesis's Eq. 18-19 use one fibre modulus)."""

    name: str
    modulus_pa: float
    poisson: float
    density_kg_m3: float
    areal_mass_kg_m2: float
    dry_thickness_m: float
    description: str = ""

    def __post_init__(self):
        check_range(f"{self.name}.modulus", self.modulus_pa, 1e9, 1e12)
        check_range(f"{self.name}.poisson", self.poisson, 0.0, 0.5)
        check_range(f"{self.name}.density_kg_m3", self.density_kg_m3, 500.0, 5000.0)
        check_range(f"{self.name}.areal_mass", self.areal_mass_kg_m2, 0.0, 2.0, lo_open=True)
        check_range(f"{self.name}.dry_thickness", self.dry_thickness_m, 0.0, 0.005, lo_open=True)

    @property
    def fibre_thickness_m(self) -> float:
        """Thickness of solid fibre per sheet: areal mass / density."""
        return self.areal_mass_kg_m2 / self.density_kg_m3


@dataclasses.dataclass(frozen=True)
class MaterialLibrary:
    elastomers: dict[str, Isotropic]
    fibres: dict[str, Fibre]
    solids: dict[str, Isotropic]
    adhesives: dict[str, Isotropic]

    def elastomer(self, name: str) -> Isotropic:
        check_choice("elastomer", name, self.elastomers)
        return self.elastomers[name]

    def fibre(self, name: str) -> Fibre:
        check_choice("fibre", name, self.fibres)
        return self.fibres[name]

    def solid(self, name: str) -> Isotropic:
        check_choice("solid", name, self.solids)
        return self.solids[name]

    def adhesive(self, name: str) -> Isotropic:
        check_choice("adhesive", name, self.adhesives)
        return self.adhesives[name]


_MATERIAL_SECTIONS = {"elastomer", "fibre", "solid", "adhesive"}


def parse_materials(raw: dict, context: str = "materials.toml") -> MaterialLibrary:
    """Builds the material library from the parsed TOML mapping (SI conversion happens here)."""
    unknown = sorted(set(raw) - _MATERIAL_SECTIONS)
    if unknown:
        raise ParameterError(f"unknown section {unknown[0]!r} in {context}; allowed: {sorted(_MATERIAL_SECTIONS)}")
    elastomers, fibres, solids, adhesives = {}, {}, {}, {}
    for name, row in raw.get("elastomer", {}).items():
        r = build(_ElastomerRow, row, f"{context} [elastomer.{name}]")
        elastomers[name] = Isotropic(name, r.modulus_kpa * KPA, r.poisson, r.description)
    for name, row in raw.get("fibre", {}).items():
        r = build(_FibreRow, row, f"{context} [fibre.{name}]")
        fibres[name] = Fibre(name, r.modulus_gpa * GPA, r.poisson, r.density_kg_m3,
                             r.areal_mass_g_m2 * 1e-3, r.dry_thickness_mm * MM, r.description)
    for name, row in raw.get("solid", {}).items():
        r = build(_SolidRow, row, f"{context} [solid.{name}]")
        solids[name] = Isotropic(name, r.modulus_gpa * GPA, r.poisson, r.description)
    for name, row in raw.get("adhesive", {}).items():
        r = build(_AdhesiveRow, row, f"{context} [adhesive.{name}]")
        check_range(f"{name}.first_tear_kpa", r.first_tear_kpa, 0.0, 1e4, lo_open=True)
        check_range(f"{name}.first_tear_thick_joint_kpa", r.first_tear_thick_joint_kpa, 0.0, 1e4, lo_open=True)
        check_range(f"{name}.joint_thickness_mm", r.joint_thickness_mm, 0.0, 10.0, lo_open=True)
        adhesives[name] = Isotropic(name, r.modulus_kpa * KPA, r.poisson, r.description,
                                    r.first_tear_kpa * KPA, r.first_tear_thick_joint_kpa * KPA,
                                    r.joint_thickness_mm * MM)
    return MaterialLibrary(elastomers, fibres, solids, adhesives)


@overrides.cached
def load_materials() -> MaterialLibrary:
    """The material library of ``skin/materials.toml``."""
    path = resources.data_path("skin", "materials.toml")
    return parse_materials(load_toml(path), path.name)


# --- Laminates ---------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class _PlyRow:
    kind: str
    thickness_mm: float
    angle_deg: float = 0.0
    fibre_volume_fraction: float | None = None


@dataclasses.dataclass(frozen=True)
class Ply:
    """One layer of an FMC: pure matrix or a unidirectional fibre lamina (SI)."""

    kind: str
    thickness_m: float
    angle_deg: float = 0.0
    fibre_volume_fraction: float = 0.0

    def __post_init__(self):
        check_choice("ply kind", self.kind, {"matrix", "fibre"})
        check_range("ply thickness_m", self.thickness_m, 0.0, 0.01, lo_open=True)
        check_range("ply angle_deg", self.angle_deg, -90.0, 90.0)
        if self.kind == "fibre":
            check_range("ply fibre_volume_fraction", self.fibre_volume_fraction, 0.0, 0.9, lo_open=True)
        elif self.fibre_volume_fraction != 0.0 or self.angle_deg != 0.0:
            raise ParameterError("a matrix ply takes no fibre_volume_fraction or angle_deg")


@dataclasses.dataclass(frozen=True)
class LaminateResponse:
    """In-plane and bending properties of a laminate (SI).

    Attributes:
      a, b, d: Eq. 22 matrices, 3 x 3.
      thickness_m: t_s.
      e2_pa: spanwise modulus under N2 alone (Eq. 25 definition).
      e2_a22_pa: Eq. 25 as printed, A22 / t_s.
      nu21: minor Poisson's ratio -eps1/eps2 under N2 alone (Eq. 26 definition).
      e2_over_em, e2_a22_over_em: the moduli over the matrix modulus (Fig. 54a).
    """

    a: np.ndarray
    b: np.ndarray
    d: np.ndarray
    thickness_m: float
    e2_pa: float
    e2_a22_pa: float
    nu21: float
    matrix_modulus_pa: float

    @property
    def e2_over_em(self) -> float:
        return self.e2_pa / self.matrix_modulus_pa

    @property
    def e2_a22_over_em(self) -> float:
        return self.e2_a22_pa / self.matrix_modulus_pa

    @property
    def spanwise_stiffness_n_per_m(self) -> float:
        """N2 per unit eps2 of a free strip: E2 t_s."""
        return self.e2_pa * self.thickness_m


@dataclasses.dataclass(frozen=True)
class Laminate:
    """An FMC lay-up with its matrix and fibre materials.

    Attributes:
      name: identifier in ``skin/laminates.toml``.
      matrix: the elastomer of the face sheets and of the laminae.
      fibre: the reinforcing fibre.
      plies: bottom to top.
    """

    name: str
    matrix: Isotropic
    fibre: Fibre
    plies: tuple[Ply, ...]
    description: str = ""

    def __post_init__(self):
        if not self.plies:
            raise ParameterError(f"laminate {self.name!r} has no plies")

    @property
    def thickness_m(self) -> float:
        return float(sum(p.thickness_m for p in self.plies))

    def ply_stiffness(self, transverse: str = "eq27") -> np.ndarray:
        """[Q-bar] of every ply in laminate axes, ``[n, 3, 3]``."""
        m, f = self.matrix, self.fibre
        out = []
        for p in self.plies:
            if p.kind == "matrix":
                out.append(clpt.isotropic_stiffness(m.modulus_pa, m.poisson))
            else:
                consts = clpt.lamina_constants(f.modulus_pa, f.poisson, m.modulus_pa, m.poisson,
                                               p.fibre_volume_fraction, transverse)
                q = clpt.stiffness_matrix(*consts)
                out.append(clpt.transformed_stiffness(q, np.radians(p.angle_deg)))
        return np.stack(out)

    def response(self, transverse: str = "eq27") -> LaminateResponse:
        """Eq. 20-26 for this stack with the chosen transverse micromechanics."""
        check_choice("transverse", transverse, set(clpt.TRANSVERSE_LAWS))
        thickness = np.array([p.thickness_m for p in self.plies])
        a, b, d = clpt.abd_matrices(self.ply_stiffness(transverse), thickness)
        t = self.thickness_m
        return LaminateResponse(a, b, d, t, float(clpt.spanwise_modulus(a, t)),
                                float(clpt.spanwise_modulus_a22(a, t)), float(clpt.minor_poisson(a)),
                                self.matrix.modulus_pa)

    def with_fibre_angle(self, angle_deg: float) -> "Laminate":
        """The same stack with every fibre ply at ``angle_deg`` (the Fig. 54 sweep)."""
        plies = tuple(dataclasses.replace(p, angle_deg=float(angle_deg)) if p.kind == "fibre" else p
                      for p in self.plies)
        return dataclasses.replace(self, name=f"{self.name}@{angle_deg:g}deg", plies=plies)


@dataclasses.dataclass(frozen=True)
class _LaminateRow:
    description: str
    matrix: str
    fibre: str
    plies: list


def parse_laminates(raw: dict, materials: MaterialLibrary, context: str = "laminates.toml") -> dict[str, Laminate]:
    unknown = sorted(set(raw) - {"laminate"})
    if unknown:
        raise ParameterError(f"unknown section {unknown[0]!r} in {context}; allowed: ['laminate']")
    out = {}
    for name, row in raw.get("laminate", {}).items():
        where = f"{context} [laminate.{name}]"
        r = build(_LaminateRow, row, where)
        matrix = materials.elastomer(r.matrix)
        fibre = materials.fibre(r.fibre)
        plies = []
        for i, prow in enumerate(r.plies):
            p = build(_PlyRow, prow, f"{where} ply {i}")
            v_f = p.fibre_volume_fraction
            if p.kind == "fibre" and v_f is None:
                v_f = fibre.fibre_thickness_m / (p.thickness_mm * MM)
            try:
                plies.append(Ply(p.kind, p.thickness_mm * MM, p.angle_deg, 0.0 if v_f is None else v_f))
            except ParameterError as exc:
                raise ParameterError(f"{where} ply {i}: {exc}") from None
        out[name] = Laminate(name, matrix, fibre, tuple(plies), r.description)
    return out


@overrides.cached
def load_laminates() -> dict[str, Laminate]:
    """All lay-ups of ``skin/laminates.toml``, by name."""
    path = resources.data_path("skin", "laminates.toml")
    return parse_laminates(load_toml(path), load_materials(), path.name)


def load_laminate(name: str) -> Laminate:
    lams = load_laminates()
    check_choice("laminate", name, lams)
    return lams[name]


# --- Honeycomb ---------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class _CellRow:
    description: str
    material: str
    angle_deg: float
    member_thickness_mm: float
    cell_height_mm: float
    cell_width_mm: float
    depth_mm: float
    rib_thickness_mm: float
    rib_raise_mm: float
    rest_fraction: float
    member_length_mm: float | None = None


@dataclasses.dataclass(frozen=True)
class HoneycombSweep:
    """The angle sweeps of Fig. 62 and 65 and the FEM reference point of §3.3.2."""

    angle_max_deg: float
    tested_angles_deg: tuple[float, ...]
    fem_global_strain: float
    fem_max_local_strain: float

    def __post_init__(self):
        check_range("sweep.angle_max_deg", self.angle_max_deg, 1.0, 80.0)
        check_range("sweep.tested_angles_deg", self.tested_angles_deg, 0.0, 80.0, lo_open=True)
        check_range("fem.global_strain", self.fem_global_strain, -1.0, 1.0)
        check_range("fem.max_local_strain", self.fem_max_local_strain, 0.0, 1.0)


@dataclasses.dataclass(frozen=True)
class _SweepRow:
    angle_max_deg: float
    tested_angles_deg: list


@dataclasses.dataclass(frozen=True)
class _FemRow:
    global_strain: float
    max_local_strain: float


def parse_honeycomb(raw: dict, materials: MaterialLibrary, context: str = "honeycomb.toml"):
    """Returns (cells by name, HoneycombSweep)."""
    allowed = {"cell", "sweep", "fem"}
    unknown = sorted(set(raw) - allowed)
    if unknown:
        raise ParameterError(f"unknown section {unknown[0]!r} in {context}; allowed: {sorted(allowed)}")
    cells = {}
    for name, row in raw.get("cell", {}).items():
        r = build(_CellRow, row, f"{context} [cell.{name}]")
        solid = materials.solid(r.material)
        cells[name] = HoneycombCell(
            name=name, angle_deg=r.angle_deg, member_thickness_m=r.member_thickness_mm * MM,
            cell_height_m=r.cell_height_mm * MM, cell_width_m=r.cell_width_mm * MM, depth_m=r.depth_mm * MM,
            modulus_pa=solid.modulus_pa, poisson=solid.poisson, rib_thickness_m=r.rib_thickness_mm * MM,
            rib_raise_m=r.rib_raise_mm * MM, rest_fraction=r.rest_fraction,
            member_length_m=None if r.member_length_mm is None else r.member_length_mm * MM,
            description=r.description)
    s = build(_SweepRow, raw.get("sweep", {}), f"{context} [sweep]")
    f = build(_FemRow, raw.get("fem", {}), f"{context} [fem]")
    sweep = HoneycombSweep(s.angle_max_deg, tuple(float(a) for a in s.tested_angles_deg),
                           f.global_strain, f.max_local_strain)
    return cells, sweep


@overrides.cached
def _honeycomb_file():
    path = resources.data_path("skin", "honeycomb.toml")
    return parse_honeycomb(load_toml(path), load_materials(), path.name)


def load_honeycomb(name: str) -> HoneycombCell:
    cells, _ = _honeycomb_file()
    check_choice("honeycomb", name, cells)
    return cells[name]


def load_honeycomb_sweep() -> HoneycombSweep:
    return _honeycomb_file()[1]


# --- Skins -----------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class _SkinRow:
    description: str
    fmc: str
    honeycomb: str
    adhesive: str
    length_mm: float
    width_mm: float
    active_length_mm: float
    inactive_end_mm: float
    n_cells: int
    stringer_diameter_mm: float
    stringer_count: int
    rod_diameter_mm: float
    adhesive_film_equivalent_mm: float
    bond_depth_mm: float
    max_test_strain: float


#: Accepted mismatch between the skin's as-built rib pitch and its honeycomb's cell height.
PITCH_RTOL = 0.05


@dataclasses.dataclass(frozen=True)
class Skin:
    """A morphing skin: FMC + honeycomb + adhesive (+ rods), with the geometry a model needs (SI).

    Attributes:
      length_m, width_m: spanwise (stretch) and chordwise size at rest.
      active_length_m: the straining part of the length at rest; inactive_end_m at each end.
      n_cells: honeycomb cells over the active length.
      stringer_diameter_m, stringer_count: sliding spanwise carbon stringers (§3.3.3).
      rod_diameter_m: chordwise stiffener rod between each pair of ribs (0: none).
      adhesive_film_m: equivalent thickness of adhesive straining with the FMC.
      bond_depth_m: depth of the bonded strip that transfers the FMC force (§3.3.4).
      max_test_strain: largest strain the thesis applied to this skin.
    """

    name: str
    fmc: Laminate
    honeycomb: HoneycombCell
    adhesive: Isotropic
    length_m: float
    width_m: float
    active_length_m: float
    inactive_end_m: float
    n_cells: int
    stringer_diameter_m: float
    stringer_count: int
    rod_diameter_m: float
    adhesive_film_m: float
    bond_depth_m: float
    max_test_strain: float
    description: str = ""

    def __post_init__(self):
        w = f"skin {self.name!r}: "
        check_range(w + "length_m", self.length_m, 0.0, 2.0, lo_open=True)
        check_range(w + "width_m", self.width_m, 0.0, 2.0, lo_open=True)
        check_range(w + "active_length_m", self.active_length_m, 0.0, self.length_m * 1.02, lo_open=True)
        check_range(w + "inactive_end_m", self.inactive_end_m, 0.0, self.length_m / 2)
        total = self.active_length_m + 2 * self.inactive_end_m
        if abs(total - self.length_m) > 0.02 * self.length_m:
            raise ParameterError(f"{w}active length + 2 inactive ends = {total * 1e3:.1f} mm differs from "
                                 f"length {self.length_m * 1e3:.1f} mm by more than 2 %")
        check_range(w + "n_cells", self.n_cells, 1, 1000)
        check_range(w + "stringer_diameter_m", self.stringer_diameter_m, 0.0, self.honeycomb.depth_m, hi_open=True)
        check_range(w + "stringer_count", self.stringer_count, 0, 1000)
        check_range(w + "adhesive_film_m", self.adhesive_film_m, 0.0, 0.01)
        check_range(w + "bond_depth_m", self.bond_depth_m, 0.0, 0.5, lo_open=True)
        check_range(w + "max_test_strain", self.max_test_strain, 0.0, 2.0, lo_open=True)
        free = self.rest_pitch_m - self.honeycomb.rib_thickness_m - self.rod_diameter_m
        check_range(w + "rod_diameter_m", self.rod_diameter_m, 0.0,
                    self.rest_pitch_m - self.honeycomb.rib_thickness_m, hi_open=True)
        if free <= 0:
            raise ParameterError(f"{w}no free FMC length between ribs")
        built = self.rest_pitch_m / self.honeycomb.rest_fraction
        if abs(built - self.honeycomb.cell_height_m) > PITCH_RTOL * self.honeycomb.cell_height_m:
            raise ParameterError(
                f"{w}n_cells={self.n_cells} gives an as-built rib pitch of {built * 1e3:.2f} mm, more than "
                f"{PITCH_RTOL:.0%} from the honeycomb's cell height {self.honeycomb.cell_height_m * 1e3:.2f} mm")

    @property
    def rest_pitch_m(self) -> float:
        """Rib pitch at 0 % skin strain."""
        return self.active_length_m / self.n_cells

    @property
    def n_ribs(self) -> int:
        return self.n_cells + 1

    def rib_positions_m(self, strain: float = 0.0) -> np.ndarray:
        """Spanwise rib centre positions ``[n_ribs]`` from the start of the active region.

        The strain is taken uniform over the active length (identical cells), so rib k sits at
        k * pitch * (1 + strain).
        """
        check_range("strain", strain, -0.5, 2.0)
        return np.arange(self.n_ribs) * self.rest_pitch_m * (1.0 + strain)

    def stringer_positions_m(self) -> np.ndarray:
        """Chordwise stringer positions ``[stringer_count]``, evenly spaced, centred on the width."""
        pitch = self.width_m / max(self.stringer_count, 1)
        return (np.arange(self.stringer_count) + 0.5) * pitch

    @property
    def free_fraction(self) -> float:
        """Share of a rib pitch over which the FMC is free to stretch (not bonded to a rib or rod)."""
        return (self.rest_pitch_m - self.honeycomb.rib_thickness_m - self.rod_diameter_m) / self.rest_pitch_m


def parse_skins(raw: dict, materials: MaterialLibrary, laminates: dict[str, Laminate],
                cells: dict[str, HoneycombCell], context: str = "skins.toml") -> dict[str, Skin]:
    unknown = sorted(set(raw) - {"skin"})
    if unknown:
        raise ParameterError(f"unknown section {unknown[0]!r} in {context}; allowed: ['skin']")
    out = {}
    for name, row in raw.get("skin", {}).items():
        r = build(_SkinRow, row, f"{context} [skin.{name}]")
        check_choice(f"skin {name!r} fmc", r.fmc, laminates)
        check_choice(f"skin {name!r} honeycomb", r.honeycomb, cells)
        out[name] = Skin(
            name=name, fmc=laminates[r.fmc], honeycomb=cells[r.honeycomb], adhesive=materials.adhesive(r.adhesive),
            length_m=r.length_mm * MM, width_m=r.width_mm * MM, active_length_m=r.active_length_mm * MM,
            inactive_end_m=r.inactive_end_mm * MM, n_cells=int(r.n_cells),
            stringer_diameter_m=r.stringer_diameter_mm * MM, stringer_count=int(r.stringer_count),
            rod_diameter_m=r.rod_diameter_mm * MM, adhesive_film_m=r.adhesive_film_equivalent_mm * MM,
            bond_depth_m=r.bond_depth_mm * MM, max_test_strain=r.max_test_strain, description=r.description)
    return out


@overrides.cached
def load_skins() -> dict[str, Skin]:
    """All skins of ``skin/skins.toml``, by name."""
    path = resources.data_path("skin", "skins.toml")
    cells, _ = _honeycomb_file()
    return parse_skins(load_toml(path), load_materials(), load_laminates(), cells, path.name)


def load_skin(name: str) -> Skin:
    skins = load_skins()
    check_choice("skin", name, skins)
    return skins[name]
