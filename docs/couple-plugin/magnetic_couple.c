// magbots.magnetic_couple: tau = m x B on magnetic segments, as a MuJoCo passive-force plugin.
//
// A measured prototype, not shipped (docs/dynamics.md, "The 40x goal is not met"; measure.py
// beside it compiles it, builds the crawler with it and times it). It gives the same
// generalized force as the default pair of site actuators per segment and field axis
// (magbots/physics/magnetic.py): for a pure torque tau on body b, each dof j on b's path to
// the world gets cdof_rot[j] . tau (a hinge's world axis, 0 for a slide), which is what
// J_n^T f - J_s^T f of the two site forces +/- f = q B gives, exactly. It runs inside
// mj_passive, i.e. at every stage of every integrator, from the current pose (xmat, cdof
// of this stage's mj_kinematics / mj_comPos) and the current ctrl.
//
// Configuration (strings, mjs plugin config):
//   bodies   space-separated names of the magnetic bodies
//   moments  3 numbers per body: its magnetic moment in the body frame, A m^2
//   field    three actuator names for B_x, B_y, B_z ("-" where the model carries no such
//            axis): the ctrl of each is that field component in tesla
// The plugin has no state; its data (ids and moments) is rebuilt from the configuration.

#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#define NAME_MAX_CHARS 1000

typedef struct {
  int n;            // number of magnetic bodies
  int* body;        // per body: its id
  int nbody;        // m->nbody
  mjtNum* acc;      // scratch, 3 per model body: the torque on its subtree (world frame)
  mjtNum* moment;   // per body: 3 numbers, body frame
  int field[3];     // actuator id whose ctrl is B_x, B_y, B_z (-1: axis not carried)
} Couple;

static const char* kAttributes[] = {"bodies", "moments", "field"};

static void couple_free(Couple* c) {
  if (c) {
    free(c->body);
    free(c->acc);
    free(c->moment);
    free(c);
  }
}

// next whitespace-separated token of *s into out (NUL-terminated); 0 when none is left
static int next_token(const char** s, char* out, int size) {
  const char* p = *s;
  while (*p == ' ' || *p == '\t' || *p == '\n') p++;
  int k = 0;
  while (*p && *p != ' ' && *p != '\t' && *p != '\n') {
    if (k + 1 >= size) return 0;
    out[k++] = *p++;
  }
  out[k] = 0;
  *s = p;
  return k > 0;
}

static Couple* couple_parse(const mjModel* m, int instance) {
  const char* bodies = mj_getPluginConfig(m, instance, "bodies");
  const char* moments = mj_getPluginConfig(m, instance, "moments");
  const char* field = mj_getPluginConfig(m, instance, "field");
  if (!bodies || !moments || !field) {
    mju_warning("magbots.magnetic_couple: config needs bodies, moments and field");
    return NULL;
  }
  char token[NAME_MAX_CHARS];
  int n = 0;
  for (const char* s = bodies; next_token(&s, token, NAME_MAX_CHARS);) n++;
  Couple* c = (Couple*)calloc(1, sizeof(Couple));
  if (!c) return NULL;
  c->n = n;
  c->body = (int*)calloc(n > 0 ? n : 1, sizeof(int));
  c->nbody = m->nbody;
  c->acc = (mjtNum*)calloc(3 * m->nbody, sizeof(mjtNum));
  c->moment = (mjtNum*)calloc(n > 0 ? 3 * n : 1, sizeof(mjtNum));
  if (!c->body || !c->acc || !c->moment) {
    couple_free(c);
    return NULL;
  }
  const char* s = bodies;
  for (int i = 0; i < n; i++) {
    next_token(&s, token, NAME_MAX_CHARS);
    int b = mj_name2id(m, mjOBJ_BODY, token);
    if (b < 0) {
      mju_warning("magbots.magnetic_couple: unknown body '%s'", token);
      couple_free(c);
      return NULL;
    }
    c->body[i] = b;
  }
  s = moments;
  for (int k = 0; k < 3 * n; k++) {
    char* end;
    if (!next_token(&s, token, NAME_MAX_CHARS)) {
      mju_warning("magbots.magnetic_couple: %d bodies need %d moment numbers", n, 3 * n);
      couple_free(c);
      return NULL;
    }
    c->moment[k] = strtod(token, &end);
    if (*end) {
      mju_warning("magbots.magnetic_couple: moment '%s' is not a number", token);
      couple_free(c);
      return NULL;
    }
  }
  if (next_token(&s, token, NAME_MAX_CHARS)) {
    mju_warning("magbots.magnetic_couple: more than %d moment numbers", 3 * n);
    couple_free(c);
    return NULL;
  }
  s = field;
  for (int a = 0; a < 3; a++) {
    if (!next_token(&s, token, NAME_MAX_CHARS)) {
      mju_warning("magbots.magnetic_couple: field needs 3 actuator names ('-': none)");
      couple_free(c);
      return NULL;
    }
    c->field[a] = -1;
    if (strcmp(token, "-") != 0) {
      c->field[a] = mj_name2id(m, mjOBJ_ACTUATOR, token);
      if (c->field[a] < 0) {
        mju_warning("magbots.magnetic_couple: unknown field actuator '%s'", token);
        couple_free(c);
        return NULL;
      }
    }
  }
  return c;
}

static int couple_nstate(const mjModel* m, int instance) { return 0; }

static int couple_init(const mjModel* m, mjData* d, int instance) {
  Couple* c = couple_parse(m, instance);
  if (!c) return -1;
  d->plugin_data[instance] = (uintptr_t)c;
  return 0;
}

static void couple_destroy(mjData* d, int instance) {
  couple_free((Couple*)d->plugin_data[instance]);
  d->plugin_data[instance] = 0;
}

static void couple_copy(mjData* dest, const mjModel* m, const mjData* src, int instance) {
  // rebuilt from the configuration (the data is a function of the model only)
  couple_free((Couple*)dest->plugin_data[instance]);
  dest->plugin_data[instance] = (uintptr_t)couple_parse(m, instance);
}

static void couple_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data, int instance) {}

static void couple_compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  const Couple* c = (const Couple*)d->plugin_data[instance];
  if (!c) return;
  mjtNum B[3];
  for (int a = 0; a < 3; a++) B[a] = c->field[a] >= 0 ? d->ctrl[c->field[a]] : 0;
  if (B[0] == 0 && B[1] == 0 && B[2] == 0) return;
  // each body's own torque: its moment in the world frame (xmat: body to world, row-major)
  // times B, tau = m x B
  mjtNum* acc = c->acc;
  mju_zero(acc, 3 * c->nbody);
  for (int i = 0; i < c->n; i++) {
    mjtNum mw[3];
    mju_mulMatVec3(mw, d->xmat + 9 * c->body[i], c->moment + 3 * i);
    mju_cross(acc + 3 * c->body[i], mw, B);
  }
  // generalized force of pure torques, J_rot^T tau summed over the bodies: a dof of body b
  // moves b's whole subtree, so it gets cdof_rot . (the torques on that subtree); children
  // come after their parent (body_parentid[b] < b), so one backward pass accumulates them
  for (int b = c->nbody - 1; b > 0; b--) {
    const mjtNum* tau = acc + 3 * b;
    for (int k = 0; k < m->body_dofnum[b]; k++) {
      int j = m->body_dofadr[b] + k;
      d->qfrc_passive[j] += mju_dot3(d->cdof + 6 * j, tau);
    }
    mju_addTo3(acc + 3 * m->body_parentid[b], tau);
  }
}

mjPLUGIN_LIB_INIT(magbots_magnetic_couple) {
  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = "magbots.magnetic_couple";
  plugin.capabilityflags |= mjPLUGIN_PASSIVE;
  plugin.nattribute = sizeof(kAttributes) / sizeof(kAttributes[0]);
  plugin.attributes = kAttributes;
  plugin.nstate = couple_nstate;
  plugin.init = couple_init;
  plugin.destroy = couple_destroy;
  plugin.copy = couple_copy;
  plugin.reset = couple_reset;
  plugin.compute = couple_compute;
  mjp_registerPlugin(&plugin);
}
