// pammorph.spring: the SPTA's spring pack (thesis §2.3.2, Fig. 14; Eq. 3's F_s) as a stateless
// actuator plugin, the three-piece curve of pammorph_mj.physics.spring.SpringCurve:
//   s <= 0:                 F = 0 (a slack tension spring does not push)
//   0 < s <= knee_start:    F = k_initial s
//   knee_start < s <= knee_end: the slope falls linearly from k_initial to k_final
//   s > knee_end:           F = F(knee_end) + k_final (s - knee_end)
// with s = L - slack_length, L the transmission length actuator_length / gear (the joint
// position or the tendon length). The force is written as a pull: with gear -1 a positive
// actuator force shortens the tendon (or moves the joint towards negative positions).
// The arithmetic is that of pammorph_mj.physics.spring.spring_force (the numpy reference).
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

#include <mujoco/mujoco.h>

#include "common.h"
#include "plugins.h"

#define PLUGIN_NAME "pammorph.spring"

// The contract (native/README.md is rendered from it): the ranges of SpringCurve.__post_init__.
static const pmAttr kAttrs[] = {
  PM_NUMBER("k_initial", NULL, "0", "1e8", "(]", "N/m", "initial rate k_i"),
  PM_NUMBER("knee_start", NULL, "0", "0.1", "[]", "m", "extension where the knee starts"),
  PM_NUMBER("knee_end", NULL, "knee_start", "0.2", "(]", "m", "extension where the knee ends"),
  PM_NUMBER("k_final", NULL, "0", "k_initial", "(]", "N/m", "final rate k_f"),
  PM_NUMBER("slack_length", NULL, "-10", "10", "[]", "m", "transmission length at which the spring is slack"),
};

static const pmContract kContract = {
  PLUGIN_NAME,
  "the SPTA's three-piece spring pack, a stateless pull on a joint or a tendon",
  kAttrs, (int)(sizeof(kAttrs) / sizeof(kAttrs[0])), NULL, 0,
};

typedef struct {
  double k1, k2, s1, s2, f2, a, slack;
  int nact, *act;
} pmSpring;

static int spring_nstate(const mjModel* m, int instance) { return 0; }

static int spring_init(const mjModel* m, mjData* d, int instance) {
  pmConfig c;
  pm_config_init(&c, m, instance, &kContract);
  pmSpring* S = (pmSpring*)calloc(1, sizeof(pmSpring));
  S->k1 = pm_number(&c, "k_initial");
  S->s1 = pm_number(&c, "knee_start");
  S->s2 = pm_number(&c, "knee_end");
  S->k2 = pm_number(&c, "k_final");
  S->slack = pm_number(&c, "slack_length");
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
  const char* const* names = pm_contract_add(&kContract);
  if (mjp_getPlugin(PLUGIN_NAME, NULL)) {
    return;
  }
  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = PLUGIN_NAME;
  plugin.capabilityflags |= mjPLUGIN_ACTUATOR;
  plugin.nattribute = kContract.nattr;
  plugin.attributes = names;
  plugin.nstate = spring_nstate;
  plugin.init = spring_init;
  plugin.destroy = spring_destroy;
  plugin.reset = spring_reset;
  plugin.compute = spring_compute;
  mjp_registerPlugin(&plugin);
}
