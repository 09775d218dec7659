// Orifice and tube laws (thesis Eq. 5-7, 13-17), ported from pammorph_mj/physics/pneumatics/
// (orifice.py, tubing.py) and path_flow in pammorph_mj/physics/pneumatics/line.py. Python's "x ** y" is pow(x, y),
// min(a, b) is "b < a ? b : a" and max(a, b) is "b > a ? b : a": kept literally.
#include "pneumatics.h"

#include <math.h>

static inline double py_max(double a, double b) { return b > a ? b : a; }
static inline double py_min(double a, double b) { return b < a ? b : a; }

void pm_gas_derive(pmGas* g) {
  double ga = g->gamma;
  g->rt = g->gas_constant * g->temperature;
  g->speed_of_sound = sqrt(ga * g->rt);
  // C2 of Eq. 6: (2/(gamma+1))^(1/(gamma-1)) sqrt(gamma/(gamma+1))
  g->c2 = pow(2.0 / (ga + 1.0), 1.0 / (ga - 1.0)) * sqrt(ga / (ga + 1.0));
  g->critical_ratio = pow(2.0 / (ga + 1.0), ga / (ga - 1.0));
  g->sqrt_2_rt = sqrt(2.0 / g->rt);
}

double pm_mass_flow(const pmGas* g, double area, double p_u, double p_d, int leak) {
  double r = py_min(py_max(p_d / p_u, 0.0), 1.0);
  double ga = g->gamma;
  if (g->law == PM_LAW_ISO6358) {
    // ISO 6358: q = C p_u rho_0 [1 - ((r - b)/(1 - b))^2]^m above b, C from the same area
    double b = g->iso_b;
    double shape = r <= b ? 1.0 : pow(py_max(1.0 - pow((r - b) / (1.0 - b), 2.0), 0.0), g->iso_m);
    double c = area * 0.8414 * g->c2 * g->sqrt_2_rt / g->iso_rho0;
    return c * p_u * g->iso_rho0 * shape;
  }
  double p_cr;
  if (g->law == PM_LAW_CONTINUOUS) {
    p_cr = g->critical_ratio;                 // continuous at r* = 0.528 (SPEC §1)
  } else {
    p_cr = leak ? g->p_cr_leak : g->p_cr;     // literal Eq. 5 (0.3, deadband 0.1)
  }
  double psi;
  if (r <= p_cr) {
    psi = g->c2;                              // Eq. 6, sonic (choked) term C2
  } else {
    double s = pow(r, 1.0 / ga);              // Eq. 6, subsonic term C1
    psi = sqrt(ga / (ga - 1.0) * py_max(s * (s - r), 0.0));
  }
  // Eq. 7: discharge coefficient polynomial
  double cd = 0.8414 + r * (-0.1001 + r * (0.8415 + r * (-3.9 + r * (4.001 - 1.6827 * r))));
  // Eq. 5: mdot = A C_d P_u psi sqrt(2 / (R T))
  return area * cd * p_u * psi * g->sqrt_2_rt;
}

typedef struct {
  const pmGas* g;
  double area, p_u, p_d;
  int up, turb, leak;
  double k1, k2, k_lam, m_switch;
} fv13Ctx;

// Eq. 15 with Eq. 16 (laminar, dP = K m) or Eq. 17 (Blasius, dP = K m^1.75 or m^1.8)
static double drop(const fv13Ctx* x, double m) {
  m = py_max(m, 0.0);
  if (x->turb) {
    return m <= x->m_switch ? x->k1 * pow(m, 1.75) : x->k2 * pow(m, 1.8);
  }
  return x->k_lam * m;
}

static double residual(const fv13Ctx* x, double m) {
  double dp = drop(x, m);
  double pu, pd;
  if (x->up) {
    pu = x->p_u - dp;
    pd = x->p_d;
  } else {
    pu = x->p_u;
    pd = x->p_d + dp;
  }
  return m - (pu > pd ? pm_mass_flow(x->g, x->area, pu, pd, x->leak) : 0.0);
}

static double fv13_residual(const void* x, double m) { return residual((const fv13Ctx*)x, m); }

// The bracketed Illinois (modified regula falsi) iteration for a root of f(ctx, .) in [lo, hi],
// f(lo) = g_lo < 0 < f(hi) = g_hi: at most n_iter steps, until |f| <= tol_abs. Returns the last
// iterate (hi when n_iter <= 0). The fv13 and isothermal tube flows share it (tubing.py's
// _fv13_illinois).
static double illinois(double (*f)(const void*, double), const void* ctx, double lo, double g_lo,
                       double hi, double g_hi, double tol_abs, int n_iter) {
  double m = hi;
  int side = 0;
  for (int it = 0; it < n_iter; it++) {
    double denom = g_hi - g_lo;
    m = denom != 0 ? (lo * g_hi - hi * g_lo) / denom : 0.5 * (lo + hi);
    double gm = f(ctx, m);
    if (fabs(gm) <= tol_abs) break;
    if (gm > 0) {
      hi = m;
      g_hi = gm;
      if (side == 1) g_lo *= 0.5;
      side = 1;
    } else {
      lo = m;
      g_lo = gm;
      if (side == -1) g_hi *= 0.5;
      side = -1;
    }
  }
  return m;
}

double pm_fv13_flow(const pmGas* g, double area, double p_u, double p_d, double length,
                    double bore, int tube_upstream, int turbulent, int leak, double guess) {
  const double tol = 1e-11;
  const int max_iter = 200;
  double m0 = pm_mass_flow(g, area, p_u, p_d, leak);
  if (m0 <= 0.0) {
    return 0.0;
  }
  fv13Ctx x = {g, area, p_u, p_d, tube_upstream, turbulent, leak, 0, 0, 0, 0};
  double rho = 0.5 * (p_u + p_d) / g->rt;             // density at the mean pressure
  double a_t = M_PI * bore * bore / 4.0;
  double c_len = length / (2.0 * bore * rho * a_t * a_t);   // dP = f m^2 c_len (Eq. 15)
  double c_re = 4.0 / (M_PI * bore * g->viscosity);        // Re = c_re m
  x.m_switch = 2e4 / c_re;
  if (turbulent) {
    x.k1 = 0.316 * pow(c_re, -0.25) * c_len;    // Eq. 17, Re <= 2e4
    x.k2 = 0.184 * pow(c_re, -0.2) * c_len;     // Eq. 17, Re > 2e4
  } else {
    x.k_lam = 64.0 / c_re * c_len;              // Eq. 16
  }
  double lo = 0.0, hi = m0;
  double g_lo = -m0, g_hi = residual(&x, m0);
  if (fabs(g_hi) <= tol * m0) {
    return m0;
  }
  int it = 0;
  // warm start: secant from the previous step's solution (as the reference, guess given)
  double x0 = py_min(py_max(guess, 0.0), 1.0) * m0;
  double g0 = residual(&x, x0);
  double x1 = py_min(py_max(x0 - g0, 0.0), m0);
  double g1 = residual(&x, x1);
  for (int k = 0; k < 6; k++) {
    if (fabs(g1) <= tol * m0) {
      break;
    }
    double denom = g1 - g0;
    double x2 = denom != 0 ? x1 - g1 * (x1 - x0) / denom : x1;
    x2 = py_min(py_max(x2, 0.0), m0);
    double g2 = residual(&x, x2);
    x0 = x1;
    g0 = g1;
    x1 = x2;
    g1 = g2;
    it++;
  }
  if (fabs(g1) <= tol * m0) {
    return x1;
  }
  // bracketed Illinois iteration on [0, m0]
  return illinois(fv13_residual, &x, lo, g_lo, hi, g_hi, tol * m0, max_iter - it);
}

//------------------------------------ isothermal tube (tubing.py) -------------------------------

#define ISO_NEWTON_MAX 60
#define ISO_NEWTON_TOL 1e-15

double pm_churchill(double re) {
  re = py_max(re, 1e-12);
  double a = pow(2.457 * 0.9 * log(py_max(re / 7.0, 1.0 + 1e-12)), 16.0);
  double b = pow(37530.0 / re, 16.0);
  return 8.0 * pow(pow(8.0 / re, 12.0) + pow(a + b, -1.5), 1.0 / 12.0);
}

static double iso_k(const pmGas* g, double m, double length, double bore) {
  double re = 4.0 * fabs(m) / (M_PI * bore * g->viscosity);
  return pm_churchill(re) * length / bore;
}

// p_1 > p_exit of p_1^2 - p_e^2 = a (K + 2 ln(p_1 / p_e))
static double iso_inlet(double a, double k, double pe) {
  double p1 = sqrt(pe * pe + a * k);
  for (int i = 0; i < ISO_NEWTON_MAX; i++) {
    double f = p1 * p1 - pe * pe - a * (k + 2.0 * log(p1 / pe));
    double step = f / (2.0 * p1 - 2.0 * a / p1);
    p1 = p1 - step;
    if (fabs(step) <= ISO_NEWTON_TOL * p1) break;
  }
  return p1;
}

// p_2 < p_in of p_in^2 - p_2^2 = a (K + 2 ln(p_in / p_2)), tube not choked
static double iso_outlet(double a, double k, double pin) {
  double p2 = sqrt(py_max(pin * pin - a * k, a));
  for (int i = 0; i < ISO_NEWTON_MAX; i++) {
    double f = p2 * p2 - pin * pin + a * (k + 2.0 * log(pin / p2));
    double step = f / (2.0 * p2 - 2.0 * a / p2);
    p2 = p2 - step;
    if (fabs(step) <= ISO_NEWTON_TOL * p2) break;
  }
  return p2;
}

static double iso_choke_image(const pmGas* g, double m, double p_in, double length, double bore) {
  double a_t = M_PI * bore * bore / 4.0;
  double k = iso_k(g, m, length, bore);
  double y = 1.0 + k + log(1.0 + k);     // y = 1/r^2: y - ln y = 1 + K
  for (int j = 0; j < ISO_NEWTON_MAX; j++) {
    double step = (y - log(y) - 1.0 - k) / (1.0 - 1.0 / y);
    y = y - step;
    if (fabs(step) <= ISO_NEWTON_TOL * y) break;
  }
  return a_t * p_in / sqrt(y) / sqrt(g->rt);
}

double pm_iso_choked_flow(const pmGas* g, double p_in, double length, double bore) {
  double a_t = M_PI * bore * bore / 4.0;
  double x0 = a_t * p_in / sqrt(g->rt) * 0.5;   // secant on m - image(m)
  double s0 = x0 - iso_choke_image(g, x0, p_in, length, bore);
  double x1 = x0 - s0;
  for (int i = 0; i < ISO_NEWTON_MAX; i++) {
    double s1 = x1 - iso_choke_image(g, x1, p_in, length, bore);
    if (fabs(s1) <= 1e-14 * x1) break;
    double den = s1 - s0;
    double x2 = den != 0 ? x1 - s1 * (x1 - x0) / den : x1;
    x0 = x1;
    s0 = s1;
    x1 = x2;
  }
  return x1;
}

// (p_inlet, p_outlet) of the tube carrying m; p_known: chamber pressure (downstream for
// inflow, upstream for exhaust), as tubing.isothermal_tube_pressures
static void iso_pressures(const pmGas* g, double m, double p_known, double length, double bore,
                          int up, double* p_in, double* p_out) {
  double a_t = M_PI * bore * bore / 4.0;
  m = py_max(m, 1e-30);
  double a = pow(m / a_t, 2.0) * g->rt;
  double k = iso_k(g, m, length, bore);
  double sqa = sqrt(a);
  if (!up) {
    double pe = py_max(p_known, sqa);
    *p_in = iso_inlet(a, k, pe);
    *p_out = pe;
    return;
  }
  int choked = a * (1.0 + k + log(p_known * p_known / a)) >= p_known * p_known;
  *p_in = p_known;
  *p_out = choked ? py_min(sqa, p_known) : iso_outlet(a, k, p_known);
}

typedef struct {
  const pmGas* g;
  double area, p_u, p_d, length, bore;
  int up, leak;
} isoCtx;

static double iso_residual(const isoCtx* x, double m) {
  double p_in, p_out;
  iso_pressures(x->g, m, x->up ? x->p_u : x->p_d, x->length, x->bore, x->up, &p_in, &p_out);
  double pu = x->up ? p_out : x->p_u;
  double pd = x->up ? x->p_d : p_in;
  return m - (pu > pd ? pm_mass_flow(x->g, x->area, pu, pd, x->leak) : 0.0);
}

static double iso_residual_v(const void* x, double m) { return iso_residual((const isoCtx*)x, m); }

double pm_iso_flow(const pmGas* g, double area, double p_u, double p_d, double length,
                   double bore, int tube_upstream, int leak) {
  const double tol = 1e-11;
  const int max_iter = 200;
  double m0 = pm_mass_flow(g, area, p_u, p_d, leak);
  if (m0 <= 0.0) return 0.0;
  isoCtx x = {g, area, p_u, p_d, length, bore, tube_upstream, leak};
  double hi = m0;
  if (tube_upstream) {
    // the choked flow bounds the exhaust only where m0 would choke the tube (as the reference)
    double m0f = py_max(m0, 1e-30);
    double a0 = pow(m0f / (M_PI * bore * bore / 4.0), 2.0) * g->rt;
    double k0 = iso_k(g, m0f, length, bore);
    if (a0 * (1.0 + k0 + log(p_u * p_u / a0)) >= p_u * p_u) {
      hi = py_min(m0, pm_iso_choked_flow(g, p_u, length, bore));
    }
  }
  double g_hi = iso_residual(&x, hi);
  if (g_hi <= tol * m0) return hi;      // converged, or the tube is choked: it passes hi
  return illinois(iso_residual_v, &x, 0.0, -hi, hi, g_hi, tol * m0, max_iter);
}

double pm_path_flow(const pmGas* g, const pmTube* t, double area, double p_res, double p_ch,
                    int leak, double* guess) {
  int into = p_res >= p_ch;
  double p_u = into ? p_res : p_ch;
  double p_d = into ? p_ch : p_res;
  double m = pm_mass_flow(g, area, p_u, p_d, leak);
  if (t->loss == PM_LOSS_FV7) {
    // Eq. 14: phi = exp(-R_t R T L / (2 P_d c)), R_t = 32 mu / D^2
    double r_t = 32.0 * g->viscosity / pow(t->bore, 2.0);
    m *= exp(-r_t * g->rt / (2.0 * p_d) * t->length / g->speed_of_sound);
  } else if (t->loss == PM_LOSS_FV13 && m > 0.0) {
    double m13 = pm_fv13_flow(g, area, p_u, p_d, t->length, t->bore, !into,
                              into ? t->turb_into : t->turb_out, leak, *guess);
    *guess = m13 / m;
    m = m13;
  } else if (t->loss == PM_LOSS_ISOTHERMAL && m > 0.0) {
    m = pm_iso_flow(g, area, p_u, p_d, t->length, t->bore, !into, leak);
  }
  return into ? m : -m;
}
