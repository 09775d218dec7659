"""Classical laminated plate theory of the flexible matrix composite (FMC), thesis §3.2.2.

Micromechanics of one unidirectional lamina (Eq. 18, 19 and the modified Eq. 27), its stiffness
matrix in material axes (Eq. 20) and laminate axes (Eq. 21), the [A], [B], [D] matrices of a
stack (Eq. 22) and the laminate's spanwise modulus and minor Poisson's ratio (Eq. 25-26).

Conventions:
  * axis 1 is chordwise, axis 2 spanwise (the stretch direction); a ply's fibre angle is measured
    from axis 1, counter-clockwise positive;
  * stress and strain vectors are (sigma_1, sigma_2, tau_12) and (eps_1, eps_2, gamma_12) with
    engineering shear strain;
  * ply coordinates z are measured from the laminate mid-plane. The thesis words h_k as the
    distance from the bottom face; with that origin a symmetric stack would not have B = 0 and D
    would not reduce to E t^3 / 12 (1 - nu^2), so the mid-plane origin of standard CLPT is used.

All functions are pure and broadcast over leading dimensions: matrices are ``[..., 3, 3]``.
"""

from __future__ import annotations

import numpy as np

TRANSVERSE_LAWS = ("eq19", "eq27")


# --- Micromechanics ----------------------------------------------------------------------------

def rule_of_mixtures(fibre_value, matrix_value, v_f):
    """Eq. 18: E_L = E_f V_f + E_m (1 - V_f); also used for the major Poisson's ratio nu_LT.

    Args:
      fibre_value, matrix_value: the property of fibre and matrix (broadcastable arrays).
      v_f: fibre volume fraction in [0, 1].
    """
    v_f = np.asarray(v_f, dtype=float)
    return fibre_value * v_f + matrix_value * (1.0 - v_f)


def transverse_modulus_eq19(e_f, e_m, v_f):
    """Eq. 19: E_T = 1 / (V_f / E_f + (1 - V_f) / E_m), equal stress in fibre and matrix.

    Bounded below by E_m for any V_f when E_f >= E_m.
    """
    v_f = np.asarray(v_f, dtype=float)
    return 1.0 / (v_f / e_f + (1.0 - v_f) / e_m)


def transverse_modulus_eq27(e_m, v_f):
    """Eq. 27: E_T = E_m (1 - V_f), fibres debonded, only the matrix section carries load."""
    return e_m * (1.0 - np.asarray(v_f, dtype=float))


def shear_modulus_series(g_f, g_m, v_f):
    """In-plane shear modulus G_LT of a lamina by the equal-stress (series) mixture rule.

    The thesis cites "similar expressions" to Eq. 18-19 for G_LT (Agarwal et al.); for shear the
    equal-stress form 1 / G_LT = V_f / G_f + (1 - V_f) / G_m is the standard one.
    """
    v_f = np.asarray(v_f, dtype=float)
    return 1.0 / (v_f / g_f + (1.0 - v_f) / g_m)


def shear_modulus_isotropic(e, nu):
    """G = E / (2 (1 + nu)) of an isotropic solid."""
    return e / (2.0 * (1.0 + nu))


def lamina_constants(e_f, nu_f, e_m, nu_m, v_f, transverse: str = "eq27"):
    """Engineering constants (E_L, E_T, nu_LT, G_LT) of a unidirectional lamina.

    Args:
      e_f, nu_f: fibre modulus [Pa] and Poisson's ratio (fibre taken isotropic).
      e_m, nu_m: matrix modulus [Pa] and Poisson's ratio.
      v_f: fibre volume fraction.
      transverse: "eq19" (perfect bond) or "eq27" (debonded fibres, the thesis's correction).
    Returns:
      tuple of arrays (E_L, E_T, nu_LT, G_LT), broadcast over the inputs.
    """
    if transverse not in TRANSVERSE_LAWS:
        raise ValueError(f"transverse={transverse!r} is not one of {TRANSVERSE_LAWS}")
    e_l = rule_of_mixtures(e_f, e_m, v_f)
    if transverse == "eq19":
        e_t = transverse_modulus_eq19(e_f, e_m, v_f)
    else:
        e_t = transverse_modulus_eq27(e_m, v_f)
    nu_lt = rule_of_mixtures(nu_f, nu_m, v_f)
    g_lt = shear_modulus_series(shear_modulus_isotropic(e_f, nu_f), shear_modulus_isotropic(e_m, nu_m), v_f)
    return e_l, e_t, nu_lt, g_lt


# --- Lamina stiffness ---------------------------------------------------------------------------

def compliance_matrix(e_l, e_t, nu_lt, g_lt):
    """Eq. 20: [S] of an orthotropic lamina in material axes, ``[..., 3, 3]``."""
    e_l, e_t, nu_lt, g_lt = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (e_l, e_t, nu_lt, g_lt)))
    s = np.zeros(e_l.shape + (3, 3))
    s[..., 0, 0] = 1.0 / e_l
    s[..., 1, 1] = 1.0 / e_t
    s[..., 0, 1] = s[..., 1, 0] = -nu_lt / e_l
    s[..., 2, 2] = 1.0 / g_lt
    return s


def stiffness_matrix(e_l, e_t, nu_lt, g_lt):
    """Eq. 20: [Q] = [S]^-1, the reduced (plane-stress) stiffness in material axes."""
    return np.linalg.inv(compliance_matrix(e_l, e_t, nu_lt, g_lt))


def isotropic_stiffness(e, nu):
    """[Q] of an isotropic layer: E / (1 - nu^2) [[1, nu, 0], [nu, 1, 0], [0, 0, (1 - nu) / 2]]."""
    return stiffness_matrix(e, e, nu, shear_modulus_isotropic(e, nu))


def stress_transform(angle_rad):
    """[T1(theta)]: laminate-axis stresses to material-axis stresses, ``[..., 3, 3]``."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    c, s = np.broadcast_arrays(np.asarray(c, dtype=float), np.asarray(s, dtype=float))
    t = np.empty(c.shape + (3, 3))
    t[..., 0, :] = np.stack([c * c, s * s, 2 * c * s], axis=-1)
    t[..., 1, :] = np.stack([s * s, c * c, -2 * c * s], axis=-1)
    t[..., 2, :] = np.stack([-c * s, c * s, c * c - s * s], axis=-1)
    return t


def strain_transform(angle_rad):
    """[T2(theta)]: laminate-axis engineering strains to material-axis strains, ``[..., 3, 3]``."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    c, s = np.broadcast_arrays(np.asarray(c, dtype=float), np.asarray(s, dtype=float))
    t = np.empty(c.shape + (3, 3))
    t[..., 0, :] = np.stack([c * c, s * s, c * s], axis=-1)
    t[..., 1, :] = np.stack([s * s, c * c, -c * s], axis=-1)
    t[..., 2, :] = np.stack([-2 * c * s, 2 * c * s, c * c - s * s], axis=-1)
    return t


def transformed_stiffness(q, angle_rad):
    """Eq. 21: [Q-bar] = [T1]^-1 [Q] [T2], the lamina stiffness in laminate axes.

    Args:
      q: ``[..., 3, 3]`` stiffness in material axes.
      angle_rad: fibre angle from axis 1, broadcastable against ``q``'s leading dimensions.
    """
    return np.linalg.inv(stress_transform(angle_rad)) @ np.asarray(q) @ strain_transform(angle_rad)


# --- Laminate --------------------------------------------------------------------------------

def ply_interfaces(thickness_m):
    """z of the ply faces from the mid-plane: ``[n + 1]`` for ``[n]`` ply thicknesses (bottom first)."""
    t = np.asarray(thickness_m, dtype=float)
    h = np.concatenate([[0.0], np.cumsum(t)])
    return h - h[-1] / 2.0


def abd_matrices(q_bar, thickness_m):
    """Eq. 22: extensional [A], coupling [B] and bending [D] stiffness of a stack.

    Args:
      q_bar: ``[..., n, 3, 3]`` stiffness of each ply in laminate axes, bottom ply first.
      thickness_m: ``[n]`` ply thicknesses.
    Returns:
      (A [N/m], B [N], D [N m]), each ``[..., 3, 3]``.
    """
    z = ply_interfaces(thickness_m)
    dz1 = (z[1:] - z[:-1])[:, None, None]
    dz2 = (z[1:] ** 2 - z[:-1] ** 2)[:, None, None]
    dz3 = (z[1:] ** 3 - z[:-1] ** 3)[:, None, None]
    q_bar = np.asarray(q_bar, dtype=float)
    a = np.sum(q_bar * dz1, axis=-3)
    b = 0.5 * np.sum(q_bar * dz2, axis=-3)
    d = np.sum(q_bar * dz3, axis=-3) / 3.0
    return a, b, d


def spanwise_modulus(a, thickness_m):
    """Eq. 25, E2 = N2 / (t_s eps_2) under N2 alone (N1 = N12 = 0): 1 / (t_s a22), a = A^-1.

    This is the modulus a free strip pulled along axis 2 shows. It equals the thesis's shortcut
    A22 / t_s only when A12 = A26 = 0 or axis 1 is inextensible; see :func:`spanwise_modulus_a22`.
    Assumes B = 0 (symmetric stack).
    """
    compliance = np.linalg.inv(a)
    return 1.0 / (thickness_m * compliance[..., 1, 1])


def spanwise_modulus_a22(a, thickness_m):
    """Eq. 25 as printed, E2 = A22 / t_s: the modulus with eps_1 = gamma_12 = 0 held."""
    return a[..., 1, 1] / thickness_m


def minor_poisson(a):
    """Eq. 26, nu21 = -eps_1 / eps_2 under N2 alone: -a12 / a22, a = A^-1.

    Eq. 26 prints the result as A22 / A12; the ratio of strains it defines is A12 / A11 when
    A16 = A26 = 0 (and the general expression here otherwise). Assumes B = 0.
    """
    compliance = np.linalg.inv(a)
    return -compliance[..., 0, 1] / compliance[..., 1, 1]


def minor_poisson_as_printed(a):
    """Eq. 26 exactly as printed, A22 / A12 (kept only to report how far it is from -eps1/eps2)."""
    return a[..., 1, 1] / a[..., 0, 1]
