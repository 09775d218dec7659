"""Experiment ``aero-loads``: the air loads on a wingtip cell in flight against the thesis's skin test loads.

Thesis Fig. 1 / §1.1: a UAV with a span-morphing cell at each wingtip; §3.4.2: the skins were
tested under 40-200 psf of lead shot, 200 psf (9.58 kPa) "for a maneuvering flight surface", with
a 2.5 mm deflection limit. Here the UAV of ``data/aero.toml`` flies four stated conditions
(cruise, climb, a 3 g pull-up, a sharp-edged gust of stated size with Pratt's alleviation
factor); for each:

1. the wing trimmed to lift = n W with both cells at the strain they reach at 620 kPa, and the
   net pressure field (:class:`~pammorph_mj.physics.aero.loads.CellPressureField`, "net": one
   sheet carrying the section's whole pressure difference, the upper bound for one skin) over
   the right cell's active region;
2. the cell (its default, converged skin: ``CellSimulation()``, skin="fe") held at 620 kPa gauge
   with that field re-evaluated every control period at the cell's current strain and span (a
   follower field that moves with the stretching skin) and handed to the skin as what it can
   carry: the spanwise mean's chordwise Legendre modes (:func:`project_span_uniform`); the
   cell's strain and the deflections (centre: centre rib + FMC mid-cell, as the thesis's laser;
   max over the FE node grid);
3. the same with the uniform 9.58 kPa of the thesis's test.

The load the skin carries is checked against the lifting line's lift on the active region's
span, and what the projection drops (the field's spanwise variation over the cell, its chordwise
part beyond the modes) is measured at every condition.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import scipy.sparse.linalg as spl

from pammorph_mj.core import units
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.units import PSF_PA
from pammorph_mj.core.inputs import Parameters
from pammorph_mj.models import cell_skin, skin_fe, skin_rom
from pammorph_mj.models.cell import SKIN_BOND_M, SKIN_TENDON
from pammorph_mj.models.cell import load_params as load_cell_params
from pammorph_mj.output.results import ExperimentResult, Figure, Line, Panel, Table
from pammorph_mj.physics import plate_fe
from pammorph_mj.physics.aero.atmosphere import G_M_S2, FlightCondition
from pammorph_mj.physics.aero.loads import CellPressureField, SkinPlacement, chord_quadrature
from pammorph_mj.physics.aero.wing import UavWing, load_params
from pammorph_mj.scene.frames import Scene, SceneFrame
from pammorph_mj.sim.cell import CellSimulation, fe_skin_scene

THESIS_PSF = 200.0


def pratt_gust_load_factor_increment(wing: UavWing, flight: FlightCondition, gust_m_s: float) -> dict:
    """Pratt-Walker sharp-edged gust: dn = rho V CL_a K_g U / (2 W/S), K_g = 0.88 mu / (5.3 + mu),
    mu = 2 (W/S) / (rho c CL_a g); CL_a from the lifting line (rest wing)."""
    rho = flight.atmosphere.density_kg_m3
    s = wing.reference_area_m2
    cla = (wing.solve(flight, 5.0, drag=False).lift_coefficient - wing.solve(flight, 0.0, drag=False).lift_coefficient) \
        / math.radians(5.0)
    ws = wing.weight_n / s
    mu = 2.0 * ws / (rho * wing.chord_m * cla * G_M_S2)
    kg = 0.88 * mu / (5.3 + mu)
    return {"lift_slope_per_rad": cla, "mass_ratio": mu, "alleviation_factor": kg,
            "load_factor_increment": rho * flight.airspeed_m_s * cla * kg * gust_m_s / (2.0 * ws)}


def conditions(wing: UavWing, p: Parameters) -> tuple[dict, dict]:
    cr = wing.params.cruise
    gust = pratt_gust_load_factor_increment(wing, cr.flight, p.gust_velocity_m_s)
    out = {
        "cruise": FlightCondition(cr.altitude_m, cr.airspeed_m_s, 1.0),
        # steady climb: lift = W cos(gamma)
        "climb": FlightCondition(cr.altitude_m, p.climb_airspeed_m_s, math.cos(math.radians(p.climb_angle_deg))),
        "pullup_3g": FlightCondition(cr.altitude_m, p.pullup_airspeed_m_s, p.pullup_load_factor),
        "gust": FlightCondition(cr.altitude_m, cr.airspeed_m_s, 1.0 + gust["load_factor_increment"]),
    }
    return out, gust


@dataclasses.dataclass(frozen=True)
class SpanUniformProjection:
    """A field on the skin reduced to what a skin loaded uniformly along its span by ``n``
    chordwise Legendre modes carries (:func:`project_span_uniform`).

    Attributes:
      modes: ``[n]`` the amplitudes of P_0 .. P_{n-1} of xi = 2 s - 1 [Pa].
      span_mean: ``[ns]`` the field's spanwise mean at the chord nodes [Pa].
      mean_pa: the field's mean over the area (= modes[0]) [Pa].
      peak_pa: the field's largest |p| at the nodes [Pa].
      spanwise_variation: max |p - span_mean| / |mean_pa| (what the spanwise-uniform load drops).
      spanwise_variation_rms: the same as an area rms over the field's rms.
      spanwise_lift_variation: max |chordwise mean(y) - mean_pa| / |mean_pa| (the section load's
        variation along the span).
      chordwise_residual: rms over the chord of span_mean minus its modal series, over the rms of
        span_mean (what the chordwise truncation drops).
      chordwise_residual_max: max |span_mean - series| at the nodes over max |span_mean|.
      spanwise_variation_at, chordwise_residual_max_at: the chord fractions s of those maxima.
    """

    modes: np.ndarray
    span_mean: np.ndarray
    mean_pa: float
    peak_pa: float
    spanwise_variation: float
    spanwise_variation_rms: float
    spanwise_lift_variation: float
    chordwise_residual: float
    chordwise_residual_max: float
    spanwise_variation_at: float
    chordwise_residual_max_at: float


def project_span_uniform(p, s, ws, wy, n_modes: int) -> SpanUniformProjection:
    """The L2 projection of a field over a rectangle onto the fields uniform along the span and
    polynomial of degree < ``n_modes`` along the chord: the spanwise mean, then its Legendre
    series. It keeps the net force and the chordwise moments of degree < n_modes (the pitching
    moment about mid-chord) exactly.

    Args:
      p: ``[ny, ns]`` the field at the nodes of a tensor quadrature [Pa].
      s: ``[ns]`` chord nodes as fractions of the skin's width; ws: their weights (sum 1).
      wy: ``[ny]`` span weights (sum 1).
    """
    p = np.asarray(p, float)
    ws, wy = np.asarray(ws, float), np.asarray(wy, float)
    pbar = wy @ p
    s = np.asarray(s, float)
    leg = np.polynomial.legendre.legvander(2.0 * s - 1.0, n_modes - 1)  # [ns, n]
    modes = (2.0 * np.arange(n_modes) + 1.0) * ((ws * pbar) @ leg)
    mean = float(modes[0])
    dev = p - pbar[None, :]
    rms = math.sqrt(float(wy @ (p**2) @ ws))
    res = pbar - leg @ modes
    rms_bar = math.sqrt(float(ws @ pbar**2))
    return SpanUniformProjection(
        modes=modes, span_mean=pbar, mean_pa=mean, peak_pa=float(np.max(np.abs(p))),
        spanwise_variation=float(np.max(np.abs(dev)) / abs(mean)) if mean else math.inf,
        spanwise_variation_rms=math.sqrt(float(wy @ (dev**2) @ ws)) / rms if rms else 0.0,
        spanwise_lift_variation=float(np.max(np.abs(p @ ws - mean)) / abs(mean)) if mean else math.inf,
        chordwise_residual=math.sqrt(float(ws @ res**2)) / rms_bar if rms_bar else 0.0,
        chordwise_residual_max=float(np.max(np.abs(res)) / np.max(np.abs(pbar))) if rms_bar else 0.0,
        spanwise_variation_at=float(s[np.argmax(np.max(np.abs(dev), axis=0))]),
        chordwise_residual_max_at=float(s[np.argmax(np.abs(res))]))


#: span nodes of the field's quadrature over the cell (Gauss-Legendre; cl(y) is smooth there)
SPAN_NODES = 16


def _skin_tendon(sim: CellSimulation) -> int:
    return mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_TENDON, SKIN_TENDON)


def active_span_m(sim: CellSimulation) -> float:
    """The FE skin's active span now (root rib centre line to tip rib centre line) [m]."""
    rom = sim.skin_rom.rom
    _, ys, _ = skin_rom.field(rom, np.zeros(rom.rank), float(sim.data.ten_length[_skin_tendon(sim)]) / rom.n_cells)
    return float(ys[-1] - ys[0])


class FieldOnSkin:
    """An ``on_control`` hook: the flight field over the converged skin's active region, from the
    cell's current strain and span, handed to the skin as its chordwise modes every ``every_s``.

    The skin's frame: x along the chord from the FE grid's first node (its leading edge), y from
    the root rib's centre line, which lies ``SKIN_BOND_M`` outboard of the cell's inboard edge.
    """

    def __init__(self, sim: CellSimulation, field, every_s: float):
        if sim.skin_rom is None:
            raise ParameterError(f"aero-loads needs the converged skin (skin='fe'), the cell has skin={sim.skin!r}")
        self.sim, self.field = sim, field
        rom = sim.skin_rom.rom
        self.width_m = float(rom.xs[-1] - rom.xs[0])
        self.x0_m = float(rom.xs[0])
        u_max = self.width_m / field.wing.chord_m
        u, wu = chord_quadrature(3, min(1.0, u_max))
        self.s, self.ws = u / u_max, wu / wu.sum()
        g, w = np.polynomial.legendre.leggauss(SPAN_NODES)
        self.gy, self.wy = 0.5 * (g + 1.0), 0.5 * w
        self.placement = SkinPlacement(tip="right", cell_index=0, leading_edge_x_m=self.x0_m, chord_sign=1.0,
                                       inboard_edge_y_m=-SKIN_BOND_M, surface="net")
        self.every = max(1, int(round(every_s / sim.default_control_dt_s)))
        self.k = 0
        self.last: SpanUniformProjection | None = None
        self.strain = self.span_m = math.nan

    def field_at(self, s, strain: float, span_m: float) -> np.ndarray:
        """``[SPAN_NODES, len(s)]`` the field at chord fractions ``s`` of the skin's width and the
        span nodes of the active region [Pa]."""
        s = np.asarray(s, float)
        x = self.x0_m + self.width_m * s
        pts = np.zeros((self.gy.size * s.size, 3))
        pts[:, 0] = np.tile(x, self.gy.size)
        pts[:, 1] = np.repeat(self.gy * span_m, s.size)
        return self.field.point_pressure_pa(pts, strain, strain, self.placement).reshape(self.gy.size, s.size)

    def project(self, strain: float, span_m: float) -> SpanUniformProjection:
        p = self.field_at(self.s, strain, span_m)
        return project_span_uniform(p, self.s, self.ws, self.wy, self.sim.skin_rom.rom.n_modes)

    def __call__(self, sim: CellSimulation) -> None:
        if self.k % self.every == 0:
            self.strain, self.span_m = max(0.0, min(1.0, sim.strain())), active_span_m(sim)
            self.last = self.project(self.strain, self.span_m)
            sim.skin_rom.set_pressure(sim.data, self.last.modes)
        self.k += 1


def _mesh_span_lift_n(field: CellPressureField, strain: float, y_lo_m: float, y_hi_m: float) -> float:
    """The lifting line's lift on the wing stations [y_lo, y_hi] of the right tip [N]."""
    sol = field.span_loading(strain, strain)
    g, w = np.polynomial.legendre.leggauss(64)
    y = y_lo_m + 0.5 * (y_hi_m - y_lo_m) * (g + 1.0)
    return float(field.flight.dynamic_pressure_pa * 0.5 * (y_hi_m - y_lo_m) * np.sum(w * sol.lift_per_span_over_q_m(y)))


def _hold(prm, supply_pa, p: Parameters, field=None, pressure_pa: float = 0.0):
    """The cell (its default skin) held at the supply, with a flight field (followed every
    ``field_update_s``) or a uniform pressure; returns (sim, hold result, hook or None)."""
    sim = CellSimulation(prm, supply_pa, skin_pressure_pa=pressure_pa)
    if sim.skin_rom is None:
        raise ParameterError(f"aero-loads needs the converged skin (skin='fe'), the cell has skin={sim.skin!r}")
    hook = FieldOnSkin(sim, field, p.field_update_s) if field is not None else None
    if hook is not None:
        hook(sim)                      # the field at rest, before the first step
        hook.k = 0
    r = sim.hold_at_supply(supply_pa, on_control=hook)
    return sim, r, hook


def modal_pressure_pa(modes, s) -> np.ndarray:
    """The pressure the skin carries at chord fractions ``s`` of its width: sum_k modes_k P_k(2 s - 1)."""
    return np.polynomial.legendre.legval(2.0 * np.asarray(s, float) - 1.0, np.asarray(modes, float))


def _measures(sim: CellSimulation, r: dict) -> dict:
    """The held cell's loads and deflections from the converged skin's state."""
    rom, sr = sim.skin_rom.rom, sim.skin_rom
    pitch = float(sim.data.ten_length[_skin_tendon(sim)]) / rom.n_cells
    xs, ys, w = skin_rom.field(rom, sr.a(sim.data), pitch)
    modes = sr.pressure(sim.data)
    area = float((xs[-1] - xs[0]) * (ys[-1] - ys[0]))
    applied = modal_pressure_pa(modes, np.linspace(0.0, 1.0, 401))
    centre = r["rib_deflection_m"] + r["fmc_rel_deflection_m"]
    return {
        "strain_at_620kpa": float(r["strain"]),
        "p_gauge_kpa": float(r["p_gauge_kpa"]),
        "peak_dp_kpa": float(np.max(np.abs(applied)) / 1e3),
        "mean_dp_kpa": float(abs(modes[0]) / 1e3),
        # P_1, P_2 integrate to 0 over the chord: the net force is the P_0 amplitude's
        # (plate convention: positive pressure pushes the skin down, -z)
        "skin_force_z_n": float(-modes[0] * area),
        "max_deflection_mm": float(np.max(np.abs(w)) * 1e3),
        "centre_deflection_mm": float(centre * 1e3),
        "rib_deflection_mm": float(r["rib_deflection_m"] * 1e3),
        "fmc_rel_deflection_mm": float(r["fmc_rel_deflection_m"] * 1e3),
        "skin_area_m2": area,
        "skin_pressure_modes_pa": [float(v) for v in modes],
    }


def _element_loads(op, p_elem) -> np.ndarray:
    """The consistent nodal load on the masters of per-element uniform pressures ``[ny-1, nx-1]``."""
    nx, ny = len(op.xs), len(op.ys)
    hx, hy = np.diff(op.xs), np.diff(op.ys)
    local = plate_fe.element_dofs(2, 2)[0]
    cache, out = {}, np.zeros(plate_fe.DOFS_PER_NODE * nx * ny)
    dofs = plate_fe.element_dofs(nx, ny)
    for e, (j, i) in enumerate((j, i) for j in range(ny - 1) for i in range(nx - 1)):
        key = (round(hx[i], 12), round(hy[j], 12))
        if key not in cache:
            cache[key] = plate_fe.pressure_load(np.array([0.0, hx[i]]), np.array([0.0, hy[j]]), 1.0)[local]
        out[dofs[e]] += p_elem[j, i] * cache[key]
    return np.asarray(op.expand.T @ out)


def fe_projection_check(sim: CellSimulation, hook: FieldOnSkin) -> dict:
    """The converged FE skin (:mod:`pammorph_mj.models.skin_fe`, linear about the membrane's
    tension: the air loads are <= 2 % of the test load) at the held cell's pitch under the flight
    field itself, its spanwise mean and the modes the reduced skin carries: what the projection
    changes in the deflection. Element means exact chordwise (quadrature breaks at the element
    edges), 2-point Gauss spanwise."""
    rom = sim.skin_rom.rom
    pitch = float(sim.data.ten_length[_skin_tendon(sim)]) / rom.n_cells
    lay = cell_skin.cell_layout(sim.params, 0.0)
    op = skin_fe.assemble(lay, subdivision=skin_rom.load_rom_params().subdivision, pitch_m=pitch)
    t = skin_fe.tensions(lay.skin, pitch)
    if not (np.allclose(op.xs, rom.xs) and len(op.ys) == len(rom.ys_ref)):
        raise ParameterError("aero-loads: the FE skin's mesh differs from the reduced skin's (skin/mujoco.toml [fe_rom])")
    s_edges = (op.xs - op.xs[0]) / hook.width_m
    u_max = hook.width_m / hook.field.wing.chord_m
    u, wu = chord_quadrature(3, min(1.0, u_max), breaks=s_edges * u_max)
    s = u / u_max
    col = np.clip(np.searchsorted(s_edges, s, side="right") - 1, 0, len(op.xs) - 2)
    g = np.array([-1.0, 1.0]) / math.sqrt(3.0)
    y = (0.5 * (op.ys[:-1] + op.ys[1:])[:, None] + 0.5 * np.diff(op.ys)[:, None] * g[None, :]).ravel()
    pts = np.zeros((y.size * s.size, 3))
    pts[:, 0], pts[:, 1] = np.tile(hook.x0_m + hook.width_m * s, y.size), np.repeat(y, s.size)
    p = hook.field.point_pressure_pa(pts, hook.strain, hook.strain, hook.placement).reshape(-1, 2, s.size).mean(axis=1)
    hy = np.diff(op.ys)
    wcol = np.zeros((s.size, len(op.xs) - 1))
    wcol[np.arange(s.size), col] = wu
    wcol /= wcol.sum(axis=0)
    full = p @ wcol                                          # [ny-1, nx-1] element means
    loads = {"full": full, "span_mean": np.tile(hy @ full / hy.sum(), (len(hy), 1)),
             "modes": np.tile(modal_pressure_pa(sim.skin_rom.pressure(sim.data), s) @ wcol, (len(hy), 1))}
    lu = spl.splu((op.k_linear + t.honeycomb * op.k_chain_unit + t.fmc * op.g_fmc).tocsc(), permc_spec="NATURAL")
    out = {}
    for name, pe in loads.items():
        uu = lu.solve(_element_loads(op, pe))
        rib, rel = skin_fe.measures(op, uu)
        out[name] = {"max_mm": float(np.max(np.abs((op.expand @ uu)[skin_fe.W::4])) * 1e3),
                     "centre_mm": float((rib + rel) * 1e3)}
    return {"fe_field_max_deflection_mm": out["full"]["max_mm"],
            "fe_field_centre_deflection_mm": out["full"]["centre_mm"],
            "fe_modes_max_deflection_mm": out["modes"]["max_mm"],
            "projection_max_deflection_change": out["modes"]["max_mm"] / out["full"]["max_mm"] - 1.0,
            "projection_centre_deflection_change": out["modes"]["centre_mm"] / out["full"]["centre_mm"] - 1.0,
            "spanwise_mean_max_deflection_change": out["span_mean"]["max_mm"] / out["full"]["max_mm"] - 1.0}


def _scene_frame(sim: CellSimulation, t: float, exaggeration: float) -> SceneFrame:
    """The deformed FMC on the FE node grid, deflection x ``exaggeration``."""
    meshes, _, _ = fe_skin_scene(sim)
    verts, tris = meshes["skin/fmc"]
    o = sim.data.site_xpos[mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_SITE, "skin_root_edge")]
    z_flat = float(o[2] + sim.params.skin_full.z_m)
    v = np.array(verts)
    v[:, 2] = z_flat - exaggeration * (z_flat - v[:, 2])
    return SceneFrame(t, meshes={"skin/fmc": (v, tris)})


def run(params: Parameters, quick: bool) -> ExperimentResult:
    p = params
    base = load_params()
    wing = UavWing(base)
    prm = load_cell_params()
    supply = units.kpa_gauge_to_pa(p.supply_kpa)
    conds, gust = conditions(wing, p)
    for name, fl in conds.items():   # each condition flyable below stall, before anything is computed
        base.check_flyable(fl, f"aero-loads {name}")

    # unloaded strain at the supply: the field is set up (trim) at it, then follows the skin
    sim0, r0, _ = _hold(prm, supply, p)
    strain0 = float(r0["strain"])

    rows, scene_frames, pressure_cols = _conditions_on_skin(wing, conds, prm, supply, strain0, p)

    # the thesis's uniform test load: the P_0 mode alone
    sim_u, r_u, _ = _hold(prm, supply, p, pressure_pa=1e3 * p.uniform_kpa)
    mu = _measures(sim_u, r_u)
    uniform = {"name": "uniform_200psf", "pressure_kpa": p.uniform_kpa, **mu,
               "within_limit": bool(mu["max_deflection_mm"] <= p.deflection_limit_mm)}
    scene_frames.append(_scene_frame(sim_u, float(len(conds)), p.scene_exaggeration))

    match, closest = _thesis_match(rows, wing)
    worst_span = max(rows, key=lambda r_: r_["field_spanwise_variation"])
    worst_chord = max(rows, key=lambda r_: r_["field_chordwise_residual"])
    worst_defl = max(rows, key=lambda r_: abs(r_["projection_max_deflection_change"]))
    summary = {
        "conditions": [{k: r_[k] for k in ("name", "altitude_m", "airspeed_m_s", "load_factor", "peak_dp_kpa",
                                           "mean_dp_kpa", "strain_at_620kpa", "max_deflection_mm")} for r_ in rows],
        "conditions_detail": rows,
        "uniform_reference": uniform,
        "unloaded": {"strain_at_620kpa": strain0, "max_deflection_mm": _measures(sim0, r0)["max_deflection_mm"]},
        "thesis_200psf": match,
        "condition_matching_200psf": "none" if not match["any_condition_within_factor_2"] else closest["name"],
        "gust": {"velocity_m_s": p.gust_velocity_m_s, **gust},
        "deflection_limit_mm": p.deflection_limit_mm,
        "max_mach": max(fl.mach for fl in conds.values()),
        "field_spanwise_variation": worst_span["field_spanwise_variation"],
        "field_spanwise_variation_condition": worst_span["name"],
        "field_chordwise_residual": worst_chord["field_chordwise_residual"],
        "field_chordwise_residual_condition": worst_chord["name"],
        "projection_integral_change": max(abs(r_["projection_integral_change"]) for r_ in rows),
        "projection_max_deflection_change": worst_defl["projection_max_deflection_change"],
        "projection_max_deflection_change_condition": worst_defl["name"],
        "skin_pressure_modes": int(sim0.skin_rom.rom.n_modes),
    }
    table, chord, figs = _present(rows, uniform, strain0, pressure_cols, p)
    notes = _notes(base, p, gust, strain0, match, closest, worst_span, worst_chord, worst_defl, summary)
    notes.append(
        "Strain under load: the air loads move the 620 kPa strain by at most "
        f"{max(abs(r_['strain_at_620kpa'] - strain0) for r_ in rows):.1e}; the uniform 9.58 kPa raises it by "
        f"{uniform['strain_at_620kpa'] - strain0:.4f} (a prestretched membrane's end pull falls under pressure "
        "at high strain, so the load extends the cell).")
    notes += compressibility_notes(conds)
    return ExperimentResult("aero-loads", [table, chord], figs, summary, scene=Scene(frames=scene_frames), notes=notes,
                            scene_caption=_scene_caption(rows, p))


def _notes(base, p, gust, strain0, match, closest, worst_span, worst_chord, worst_defl, summary) -> list[str]:
    return [
        f"Conditions (chosen, data/aero.toml UAV, {base.aircraft.mass_kg:g} kg): cruise "
        f"{base.cruise.airspeed_m_s:g} m/s; climb {p.climb_airspeed_m_s:g} m/s at {p.climb_angle_deg:g} deg "
        f"(n = cos gamma); pull-up n = {p.pullup_load_factor:g} at {p.pullup_airspeed_m_s:g} m/s; sharp-edged "
        f"vertical gust {p.gust_velocity_m_s:g} m/s at cruise with Pratt's K_g = {gust['alleviation_factor']:.2f} "
        f"(dn = {gust['load_factor_increment']:.2f}); all at {base.cruise.altitude_m:g} m.",
        "Field: the 'net' surface (one sheet carrying the whole section pressure difference, lift pushes the "
        "skin up), evaluated over the converged skin's active region (root rib to tip rib centre line) at "
        f"the cell's current strain and span every {1e3 * p.field_update_s:g} ms, and handed to the skin as "
        f"its {summary['skin_pressure_modes']} chordwise Legendre modes of the spanwise mean (the L2 projection "
        "onto loads uniform along the span, which the reduced skin assumes; it keeps the net force and the "
        f"mid-chord moment). The wing trimmed at both cells' unloaded 620 kPa strain ({strain0:.3f}). "
        "Deflection: magnitude (the air load lifts the skin; the thesis's lead-shot load pushed it down).",
        "What the projection drops: along the cell's span the section load (the lifting line's cl, falling "
        f"towards the tip) varies by up to {100 * worst_span['field_spanwise_lift_variation']:.0f} % of its mean, "
        f"so the field departs from its spanwise mean by up to {100 * worst_span['field_spanwise_variation']:.0f} "
        f"% of the mean pressure, at x/c = {worst_span['field_spanwise_variation_at_x_over_c']:.2f} "
        f"(rms {100 * worst_span['field_spanwise_variation_rms']:.0f}"
        f" % of the field's; {worst_span['name']}); "
        f"the chordwise part beyond the modes is {100 * worst_chord['field_chordwise_residual']:.0f} % rms of "
        f"the spanwise mean ({worst_chord['name']}; at most {100 * worst_chord['field_chordwise_residual_max']:.0f} "
        f"% of its peak, at x/c = {worst_chord['field_chordwise_residual_max_at_x_over_c']:.2f}). The applied "
        "load's integral equals the field's to "
        f"{summary['projection_integral_change']:.1e}. On the converged FE skin itself (linear about its "
        "tension) the carried modes give a max deflection "
        f"{100 * summary['projection_max_deflection_change']:+.1f} % from the full field's "
        f"({summary['projection_max_deflection_change_condition']}; spanwise mean alone "
        f"{100 * worst_defl['spanwise_mean_max_deflection_change']:+.1f} %, centre deflection "
        f"{100 * worst_defl['projection_centre_deflection_change']:+.1f} %).",
        f"200 psf is {match['thesis_load_over_wing_loading']:.0f} x this UAV's wing loading; the closest condition "
        f"({closest['name']}) peaks at {match['closest_peak_over_200psf']:.3f}"
        " of it. None of the UAV's conditions corresponds to 200 psf: it is a manoeuvring load of a much heavier, "
        "faster flight surface.",
        f"Scene: one frame per condition (then the uniform case), the FMC on the FE node grid, deflection "
        f"exaggerated x{p.scene_exaggeration:g}.",
    ]


INCOMPRESSIBLE_MACH = 0.3   # the usual bound of incompressible aerodynamics (density change < ~5 %)


def compressibility_notes(conds: dict) -> list[str]:
    """A note for each condition past :data:`INCOMPRESSIBLE_MACH`: the section (NeuralFoil) and
    lifting-line models are incompressible; Prandtl-Glauert's 1/sqrt(1 - M^2) says by how much
    the loads are underestimated."""
    notes = []
    for name, fl in conds.items():
        m = fl.mach
        if m > INCOMPRESSIBLE_MACH:
            pg = 1.0 / math.sqrt(1.0 - m * m) if m < 1.0 else math.inf
            notes.append(f"COMPRESSIBILITY: {name} flies at Mach {m:.2f} (> {INCOMPRESSIBLE_MACH:g}); the models are "
                         f"incompressible, so its pressures are low by about {100 * (pg - 1):.0f} % (Prandtl-Glauert "
                         f"1/sqrt(1 - M^2) = {pg:.2f}); treat them as indicative.")
    return notes


def _thesis_match(rows: list[dict], wing) -> tuple[dict, dict]:
    """Which condition is nearest the thesis's 200 psf test load, and how far (summary figures)."""
    thesis_pa = THESIS_PSF * PSF_PA
    # the air's own peak (before the skin's projection) against the test load
    closest = min(rows, key=lambda r_: abs(math.log(r_["field_peak_dp_kpa"] * 1e3 / thesis_pa)))
    pull = next(r_ for r_ in rows if r_["name"] == "pullup_3g")
    ws = wing.weight_n / wing.reference_area_m2
    match = {
        "closest_condition": closest["name"],
        "closest_peak_over_200psf": closest["field_peak_dp_kpa"] * 1e3 / thesis_pa,
        "any_condition_within_factor_2": bool(any(0.5 <= r_["field_peak_dp_kpa"] * 1e3 / thesis_pa <= 2.0
                                                  for r_ in rows)),
        # mean pressure scales with the load factor at a given speed: the load factor whose mean
        # pressure on the cell would be 200 psf (far beyond the airframe and the section's stall)
        "load_factor_for_200psf_mean": pull["load_factor"] * thesis_pa / (1e3 * pull["mean_dp_kpa"]),
        "wing_loading_pa": ws,
        "thesis_load_over_wing_loading": thesis_pa / ws,
    }
    return match, closest


def _scene_caption(rows: list[dict], p) -> str:
    """Which condition the 3-D view shows at which time."""
    names = [_CONDITION_NAMES.get(r_["name"], r_["name"].replace("_", " ")) for r_ in rows] + ["200 psf (thesis)"]
    return (f"FMC at 620 kPa, deflection x{p.scene_exaggeration:g}; "
            + ", ".join(f"t={k} {n}" for k, n in enumerate(names)))


#: how the figures name the conditions
_CONDITION_NAMES = {"pullup_3g": "pull-up 3 g", "uniform_200psf": "200 psf (thesis)"}


def _present(rows: list[dict], uniform: dict, strain0: float, pressure_cols: dict, p):
    """The conditions and chordwise tables and their figures."""
    names = [r_["name"] for r_ in rows] + ["uniform_200psf"]
    allr = rows + [uniform]
    table = Table("conditions", {
        "condition": np.arange(len(allr)),
        "load_factor": np.array([r_.get("load_factor", math.nan) for r_ in allr]),
        "airspeed_m_s": np.array([r_.get("airspeed_m_s", math.nan) for r_ in allr]),
        "peak_dp_kpa": np.array([r_["peak_dp_kpa"] for r_ in allr]),
        "field_peak_dp_kpa": np.array([r_.get("field_peak_dp_kpa", r_["peak_dp_kpa"]) for r_ in allr]),
        "mean_dp_kpa": np.array([r_["mean_dp_kpa"] for r_ in allr]),
        "strain_at_620kpa": np.array([r_["strain_at_620kpa"] for r_ in allr]),
        "strain_change_1e3": 1e3 * (np.array([r_["strain_at_620kpa"] for r_ in allr]) - strain0),
        "max_deflection_mm": np.array([r_["max_deflection_mm"] for r_ in allr]),
        "fe_field_max_deflection_mm": np.array([r_.get("fe_field_max_deflection_mm", math.nan) for r_ in allr]),
        "centre_deflection_mm": np.array([r_["centre_deflection_mm"] for r_ in allr]),
        "limit_mm": np.full(len(allr), p.deflection_limit_mm)})
    chord = Table("chordwise", pressure_cols)
    cats = tuple(_CONDITION_NAMES.get(n, n.replace("_", " ")) for n in names)
    figs = [
        Figure("conditions", "Air loads on the wingtip cell vs the thesis's 200 psf test load (620 kPa)", (
            Panel("pressure difference on the cell", "condition", "pressure difference (kPa)", (
                Line("conditions", "condition", "field_peak_dp_kpa", "peak of the field", "^"),
                Line("conditions", "condition", "peak_dp_kpa", "peak carried", "o"),
                Line("conditions", "condition", "mean_dp_kpa", "mean", "s")), logy=True, categories=cats),
            Panel("deflection (max over the FMC)", "condition", "max |w| (mm)", (
                Line("conditions", "condition", "max_deflection_mm", "max |w|", "o"),
                Line("conditions", "condition", "fe_field_max_deflection_mm", "FE skin, full field (linear)", "^"),
                Line("conditions", "condition", "limit_mm", "2.5 mm limit", "k--")), logy=True, categories=cats),
            Panel(f"strain at 620 kPa minus unloaded {strain0:.4f}", "condition", "strain change x 1e3", (
                Line("conditions", "condition", "strain_change_1e3", "strain change", "o"),), categories=cats),
        ), ncols=3),
        Figure("chordwise", "Pressure difference across the cell (settled, net field)", (
            Panel("flight field, spanwise mean over the cell", "x/c", "p_lower - p_upper (Pa)", tuple(
                Line("chordwise", "x_over_c", f"dp_pa_{r_['name']}", cats[k]) for k, r_ in enumerate(rows))),
            Panel("carried by the skin (its chordwise modes)", "x/c", "p_lower - p_upper (Pa)", tuple(
                Line("chordwise", "x_over_c", f"dp_modes_pa_{r_['name']}", cats[k]) for k, r_ in enumerate(rows))),
        ), ncols=2),
    ]
    return table, chord, figs


def _conditions_on_skin(wing, conds: dict, prm, supply: float, strain0: float, p):
    """Each flight condition's pressure field on the cell held at the supply: the condition
    rows, one scene frame each and the chordwise pressure (spanwise mean and the modes)."""
    rows, scene_frames = [], []
    s_plot = np.linspace(0.0, 1.0, 129)
    pressure_cols = {}
    for k, (name, fl) in enumerate(conds.items()):
        alpha = wing.trim_alpha_deg(fl, strain0, strain0)
        field = CellPressureField(wing, fl, alpha_deg=alpha)
        sim, r, hook = _hold(prm, supply, p, field=field)
        m = _measures(sim, r)
        proj = hook.last
        st, span = hook.strain, hook.span_m
        # the load the field represents: the lifting line's lift over the active region's span
        y0 = wing.cell_inboard_station_m(0, st) + SKIN_BOND_M
        lift = _mesh_span_lift_n(field, st, y0, y0 + span)
        # the field's integral over the region it was evaluated on, and the carried modes' there
        field_force = -float(hook.wy @ hook.field_at(hook.s, st, span) @ hook.ws) * hook.width_m * span
        carried_force = -float(sim.skin_rom.pressure(sim.data)[0]) * hook.width_m * span
        q = fl.dynamic_pressure_pa
        rows.append({"name": name, "altitude_m": fl.altitude_m, "airspeed_m_s": fl.airspeed_m_s,
                     "load_factor": fl.load_factor, **m, "alpha_deg": float(alpha), "dynamic_pressure_pa": q,
                     "wing_lift_coefficient": float(fl.load_factor * wing.weight_n / (q * wing.reference_area_m2)),
                     "field_peak_dp_kpa": proj.peak_pa / 1e3,
                     "field_force_z_n": field_force,
                     "projection_integral_change": float(carried_force / field_force - 1.0),
                     "field_spanwise_variation": proj.spanwise_variation,
                     "field_spanwise_variation_rms": proj.spanwise_variation_rms,
                     "field_spanwise_lift_variation": proj.spanwise_lift_variation,
                     "field_chordwise_residual": proj.chordwise_residual,
                     "field_chordwise_residual_max": proj.chordwise_residual_max,
                     "field_spanwise_variation_at_x_over_c": proj.spanwise_variation_at * hook.width_m / wing.chord_m,
                     "field_chordwise_residual_max_at_x_over_c":
                         proj.chordwise_residual_max_at * hook.width_m / wing.chord_m,
                     **fe_projection_check(sim, hook),
                     "lifting_line_lift_on_mesh_n": lift,
                     "field_integral_relative_error": float(m["skin_force_z_n"] / lift - 1.0),
                     "within_limit": bool(m["max_deflection_mm"] <= p.deflection_limit_mm)})
        # the settled field across the chord: its spanwise mean, and what the skin carries
        pressure_cols["x_over_c"] = hook.width_m * s_plot / wing.chord_m
        pressure_cols[f"dp_pa_{name}"] = -(hook.wy @ hook.field_at(s_plot, st, span))
        pressure_cols[f"dp_modes_pa_{name}"] = -modal_pressure_pa(m["skin_pressure_modes_pa"], s_plot)
        scene_frames.append(_scene_frame(sim, float(k), p.scene_exaggeration))
    return rows, scene_frames, pressure_cols
