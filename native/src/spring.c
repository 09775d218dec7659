// pammorph.spring: the SPTA's spring pack (thesis §2.3.2, Fig. 14; Eq. 3's F_s) as a stateless
// actuator plugin, the three-piece curve of pammorph_mj.spta.SpringCurve:
//   s <= 0:                 F = 0 (a slack tension spring does not push)
//   0 < s <= knee_start:    F = k_initial s
//   knee_start < s <= knee_end: the slope falls linearly from k_initial to k_final
//   s > knee_end:           F = F(knee_end) + k_final (s - knee_end)
// with s = L - slack_length, L the transmission length actuator_length / gear (the joint
// position or the tendon length). The force is written as a pull: with gear -1 a positive
// actuator force shortens the tendon (or moves the joint towards negative positions).
// The arithmetic is that of Spta.spring_force_scalar (the coupling's per-step Python path).
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

#include <mujoco/mujoco.h>

#include "common.h"
#include "plugins.h"

#define PLUGIN_NAME "pammorph.spring"

static const char* const kAttributes[] = {"k_initial", "knee_start", "knee_end", "k_final",
                                          "slack_length"};

typedef struct {
  double k1, k2, s1, s2, f2, a, slack;
  int nact, *act;
} pmSpring;

static int spring_nstate(const mjModel* m, int instance) { return 0; }

static int spring_init(const mjModel* m, mjData* d, int instance) {
  pmConfig c;
  pm_config_init(&c, m, instance, PLUGIN_NAME);
  pmSpring* S = (pmSpring*)calloc(1, sizeof(pmSpring));
  // the ranges of SpringCurve.__post_init__
  S->k1 = pm_num(&c, "k_initial", NAN, 0.0, 1e8, 1, 0, "N/m");
  S->s1 = pm_num(&c, "knee_start", NAN, 0.0, 0.1, 0, 0, "m");
  S->s2 = pm_num(&c, "knee_end", NAN, S->s1, 0.2, 1, 0, "m");
  S->k2 = pm_num(&c, "k_final", NAN, 0.0, S->k1, 1, 0, "N/m");
  S->slack = pm_num(&c, "slack_length", NAN, -10.0, 10.0, 0, 0, "m");
  S->act = (int*)malloc(sizeof(int) * (m->nu ? m->nu : 1));
  for (int a = 0; a < m->nu && !c.err[0]; a++) {
    if (m->actuator_plugin[a] != instance) continue;
    const char* an = mj_id2name(m, mjOBJ_ACTUATOR, a);
    if (m->actuator_actnum[a] != 0 || m->actuator_dyntype[a] != mjDYN_NONE) {
      pm_fail(&c, "actuator '%s' is stateless: it needs actdim=\"0\" and dyntype none", an ? an : "");
    }
    if (m->actuator_gear[6 * a] == 0.0) {
      pm_fail(&c, "actuator '%s' needs a non-zero gear", an ? an : "");
    }
    S->act[S->nact++] = a;
  }
  if (!c.err[0] && !S->nact) pm_fail(&c, "no actuator references this instance");
  if (c.err[0]) {
    mju_warning("%s", c.err);
    free(S->act);
    free(S);
    return -1;
  }
  S->a = 0.5 * (S->k2 - S->k1) / (S->s2 - S->s1);
  // SpringCurve.force_at_knee_end_n: k1 s1 + (k1 + k2)/2 (s2 - s1)
  S->f2 = S->k1 * S->s1 + 0.5 * (S->k1 + S->k2) * (S->s2 - S->s1);
  d->plugin_data[instance] = (uintptr_t)S;
  return 0;
}

static void spring_destroy(mjData* d, int instance) {
  pmSpring* S = (pmSpring*)d->plugin_data[instance];
  if (S) {
    free(S->act);
    free(S);
  }
  d->plugin_data[instance] = 0;
}

static void spring_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data, int instance) {}

static double curve(const pmSpring* S, double s) {
  if (s <= 0.0) return 0.0;
  if (s <= S->s1) return S->k1 * s;
  if (s <= S->s2) {
    double u = s - S->s1;
    return S->k1 * S->s1 + S->k1 * u + S->a * u * u;
  }
  return S->f2 + S->k2 * (s - S->s2);
}

static void spring_compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  pmSpring* S = (pmSpring*)d->plugin_data[instance];
  for (int n = 0; n < S->nact; n++) {
    int a = S->act[n];
    double length = d->actuator_length[a] / m->actuator_gear[6 * a];
    d->actuator_force[a] = curve(S, length - S->slack);
  }
}

void pm_register_spring(void) {
  if (mjp_getPlugin(PLUGIN_NAME, NULL)) {
    return;
  }
  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = PLUGIN_NAME;
  plugin.capabilityflags |= mjPLUGIN_ACTUATOR;
  plugin.nattribute = sizeof(kAttributes) / sizeof(kAttributes[0]);
  plugin.attributes = kAttributes;
  plugin.nstate = spring_nstate;
  plugin.init = spring_init;
  plugin.destroy = spring_destroy;
  plugin.reset = spring_reset;
  plugin.compute = spring_compute;
  mjp_registerPlugin(&plugin);
}
