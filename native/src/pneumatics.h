// The valve-port -> tube -> chamber laws, one simulation in plain doubles: a line-for-line
// port of pammorph_mj/physics/pneumatics/ (orifice Eq. 5-7, tube Eq. 13-17) so that the native
// plugin reproduces the Python reference's floating-point operations.
#ifndef PAMMORPH_NATIVE_PNEUMATICS_H_
#define PAMMORPH_NATIVE_PNEUMATICS_H_

enum { PM_LAW_CONTINUOUS = 0, PM_LAW_THESIS, PM_LAW_ISO6358 };
enum { PM_LOSS_NONE = 0, PM_LOSS_FV7, PM_LOSS_FV13, PM_LOSS_ISOTHERMAL };

typedef struct {
  // air (SPEC §1): R, T, gamma, p_atm, mu
  double gas_constant, temperature, gamma, p_atm, viscosity;
  // derived as pammorph_mj.physics.pneumatics.air.Air computes them
  double rt;             // R T
  double speed_of_sound; // c = sqrt(gamma R T)
  double c2;             // sonic term C2 of Eq. 6
  double critical_ratio; // (2/(gamma+1))^(gamma/(gamma-1))
  double sqrt_2_rt;      // sqrt(2 / (R T))
  // orifice law
  int law;
  double p_cr, p_cr_leak, iso_b, iso_m, iso_rho0;
} pmGas;

typedef struct {
  int loss;                 // PM_LOSS_*
  double length, bore;      // m
  int turb_into, turb_out;  // fv13 friction law per direction (1: Blasius, 0: laminar)
} pmTube;

// fills the derived members of g from the primary ones
void pm_gas_derive(pmGas* g);

// Eq. 5-7: mass flow from the upstream to the downstream side (kg/s, >= 0)
double pm_mass_flow(const pmGas* g, double area, double p_u, double p_d, int leak);

// Eq. 15-17 iterated with Eq. 5: orifice flow with the Darcy tube drop, warm-started from
// guess (m / m_0 of the previous step), tol 1e-11, at most 200 iterations; returns m
double pm_fv13_flow(const pmGas* g, double area, double p_u, double p_d, double length,
                    double bore, int tube_upstream, int turbulent, int leak, double guess);

// Churchill (1977) Darcy friction factor of a smooth tube, all Reynolds numbers
double pm_churchill(double re);

// the largest flow an isothermal tube passes from inlet pressure p_in (exit velocity sqrt(R T))
double pm_iso_choked_flow(const pmGas* g, double p_in, double length, double bore);

// orifice in series with an isothermal compressible tube (tubing.isothermal_flow): bracketed
// Illinois iteration on the flow, tol 1e-11, at most 200 iterations; returns m
double pm_iso_flow(const pmGas* g, double area, double p_u, double p_d, double length,
                   double bore, int tube_upstream, int leak);

// signed flow into the chamber through one valve path (reservoir <-> orifice <-> tube <->
// chamber) with the tube's loss model; *guess is the fv13 warm start, updated in place
double pm_path_flow(const pmGas* g, const pmTube* t, double area, double p_res, double p_ch,
                    int leak, double* guess);

#endif  // PAMMORPH_NATIVE_PNEUMATICS_H_
