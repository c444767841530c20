// rover_sim.soil -- a MuJoCo engine plugin: rigid wheels on a deformable sand layer.
//
// Each physics step, for every wheel named in the config, the plugin evaluates the semi-empirical
// terramechanics of a rigid wheel (Wong & Reece 1967; Wong, Theory of Ground Vehicles) on the
// sand surface under it and applies the resulting force and torque to the wheel body
// (passive capability, d->qfrc_passive):
//
//   normal stress   Bekker pressure-sinkage k (z_p + z')^n, k = k_c/b + k_phi, over the Wong-Reece
//                   contact arc: front region theta_m..theta_f at the local sinkage
//                   z' = r (cos theta - cos theta_f), rear region 0..theta_m mapped onto the front
//                   (theta_m = (c1 + c2 s) theta_f, held within [0, theta_f]); reloading elastic
//                   (slope K_e) below the yield pressure a earlier pass left (Chrono SCM's rule),
//                   so that a wheel in a rut sinks less: sigma = min(K_e z', k (z_p + z')^n),
//                   z_p the plastic sinkage on record;
//   shear           Janosi-Hanamoto tau = tau_max (1 - exp(-j/K)) on loose sand, Wong's hump curve
//                   (peak at K_w, residual K_r tau_max) on sand compacted by earlier passes, blended
//                   by the compaction degree; tau_max = c + sigma tan(phi);
//                   j(theta) = w_roll r[(theta_f - theta) - (sin theta_f - sin theta)]
//                              + u r (sin theta_f - sin theta),
//                   the Wong-Reece displacement with the slip u = (omega r - v)/(omega r) held as a
//                   relaxing state (du/dt = ((omega r - v) - |omega r| u) / L, L the contact chord),
//                   which stays defined at standstill, where it is a spring;
//   lateral         Ishigami et al. 2007: tau_y with j_y = -q r (theta_f - theta), q the relaxed
//                   lateral slip (-> v_y / |omega r|), plus the bulldozing resistance of the side
//                   berm R_b = D1 (c h + D2 rho g h^2 / 2) against the lateral motion;
//   damping         a vertical damping of the contact patch (Chrono SCM's), R A v_z;
//   floor           where a tyre presses through the layer, MuJoCo's contact with the floor
//                   carries it; with floor_breakaway_ratio > 1 its friction is the static grip
//                   mu_s and the plugin gives back what the exponential Stribeck law
//                   mu(v) = mu_k + (mu_s - mu_k) exp(-|v|/v_s) takes off while it slides
//                   (wheel.c, floor_breakaway).
//
// w_roll = tanh(V / v_roll), V = max(|v_x|, |omega r|): the rolling-only terms (the zero-slip
// displacement and the compaction resistance) fade out at standstill, so a standing wheel feels
// no horizontal force but its shear spring's.
//
// Rut memory (plugin_state): a grid over the track holds each node's plastic sinkage z_p below the
// initial surface (the model's heightfield); every wheel raises it to the depth its rim reached
// (less the elastic rebound), and every later wheel reads it. A run starts at z_p = 0.
//
// plugin_state: per wheel NSTATE_WHEEL = 6 states (soil.h's WHEEL_STATE_SLOTS: u, q, the travel
// direction, the cosine of the last entry angle, the floor's load, the travel back against the
// direction), then the grid's z_p,
// row-major along y.
// sensor (needstage VEL, after the passive call of the same forward pass): per wheel
//   NSENSOR_WHEEL = 7 columns (soil.h's SENSOR_SLOTS): normal load N, longitudinal force N
//   (+ forward), lateral force N (+ wheel's left), soil torque about the axle N m (+ with
//   forward rolling), sinkage m, slip ratio, slip angle rad.
//
// The plugin holds its own boundary (a saved model.xml is loaded by plain MuJoCo): every
// attribute is checked at creation (the soil parameters in the ranges of soil.h, as
// rover_sim/soil/presets.py checks them) and refused naming it; a wheel whose state is not finite
// gets no soil force and a warning (wheel.c). This file: the configuration, the callbacks, the
// state's advance and the layout read by the tests; wheel.c: one wheel's terramechanics.

#define _USE_MATH_DEFINES
#define _POSIX_C_SOURCE 200809L  /* strtok_r under -std=c11 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mjplugin.h>
#include <mujoco/mujoco.h>

#include "../plugin_config.h"
#include "soil.h"
#include "soil_math.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif
#define U_MAX 100.0  // relaxed slips are bounded where the shear is saturated anyway

#define PARAMETER_NAME(id, name, unit, low, high, low_open, high_open) name,
static const char* ATTRIBUTES[] = {"wheels", "wheel_geoms", "hfield_geom", "grid", "floor_z",
                                   SOIL_PARAMETERS(PARAMETER_NAME)};

typedef struct {  // an accepted range: [low, high] (INFINITY: none), either end open
  const char *name, *unit;
  double low, high;
  int low_open, high_open;
} Range;

#define PARAMETER_RANGE(id, name, unit, low, high, low_open, high_open) \
  {name, unit, low, high, low_open, high_open},
static const Range PARAMETER[NPARAMETER] = {SOIL_PARAMETERS(PARAMETER_RANGE)};
static const Range CELL = {"rut_cell_m", "m", CELL_MIN, CELL_MAX, 0, 0};

//---------------------------------- configuration ------------------------------------------------

// a finite number in range r, else a warning in the words of presets.py (checks.number):
// "<name> must be a finite number <bounds> <unit>, got '<text>'"
static int in_range(const Range* r, const char* text, double* v, const char* where) {
  if (!parse_number(text, v) && in_bounds(*v, r->low, r->high, r->low_open, r->high_open)) {
    return 0;
  }
  char bounds[96];
  bounds_text(bounds, sizeof(bounds), r->low, r->high, r->low_open, r->high_open);
  mju_warning("rover_sim.soil: %s must be a finite number %s%s%s, got '%.64s'%s", r->name, bounds,
              r->unit[0] ? " " : "", r->unit, text ? text : "", where);
  return -1;
}

static int cfg_number(const mjModel* m, int instance, const char* key, double* v) {
  const char* s = mj_getPluginConfig(m, instance, key);
  if (!parse_number(s, v)) return 0;
  mju_warning("rover_sim.soil: config '%s' must be a finite number, got '%.64s'", key,
              s ? s : "");
  return -1;
}

// a whole word as an integer in [lo, hi], else -1
static int parse_count(const char* s, long lo, long hi, int* v) {
  char* end = NULL;
  long x = strtol(s, &end, 10);
  if (end == s || *end != 0 || x < lo || x > hi) return -1;
  *v = (int)x;
  return 0;
}

typedef struct {  // the rut grid: node (0, 0) at (x0, y0) (m, world), nx x ny nodes cell m apart
  double x0, y0, cell;
  int nx, ny;
} Grid;

// 'grid' = "x0 y0 nx ny cell": 2 or more nodes each way, at most MAX_GRID_NODES in all, the cell
// in CELL's range; quiet: no warning (nstate, before init reports it)
static int read_grid(const mjModel* m, int instance, Grid* p, int quiet) {
  char buf[256], *w[6];
  const char* s = mj_getPluginConfig(m, instance, "grid");
  int n = cfg_words(m, instance, "grid", buf, sizeof(buf), w, 6);
  if (n != 5 || parse_number(w[0], &p->x0) || parse_number(w[1], &p->y0) ||
      parse_count(w[2], 2, MAX_GRID_NODES, &p->nx) || parse_count(w[3], 2, MAX_GRID_NODES, &p->ny) ||
      (long long)p->nx * p->ny > MAX_GRID_NODES) {
    if (!quiet) {
      mju_warning("rover_sim.soil: 'grid' must be 'x0 y0 nx ny cell' (finite x0, y0 in m; "
                  "nx, ny >= 2 nodes, at most %d in all), got '%.64s'", MAX_GRID_NODES,
                  s ? s : "");
    }
    return -1;
  }
  if (quiet) return parse_number(w[4], &p->cell) || !(p->cell > 0) ? -1 : 0;
  return in_range(&CELL, w[4], &p->cell, " (the cell of 'grid')");
}

static int wheel_count(const mjModel* m, int instance) {
  char buf[1024], *w[MAX_WHEELS + 1];
  int n = cfg_words(m, instance, "wheels", buf, sizeof(buf), w, MAX_WHEELS + 1);
  return n > MAX_WHEELS ? -1 : n;
}

// the soil parameters, each in its range (the first out of range is named). The floor's
// breakaway came later: a model saved before it (no floor_breakaway_ratio, no
// floor_stribeck_speed_m_s) loads as it ran, without a breakaway (ratio 1; v_s then unused).
static int read_parameters(const mjModel* m, int instance, double v[NPARAMETER]) {
  for (int i = 0; i < NPARAMETER; i++) {
    const char* text = mj_getPluginConfig(m, instance, PARAMETER[i].name);
    int later = i == P_FLOOR_BREAKAWAY || i == P_FLOOR_STRIBECK;
    if (later && (!text || !text[0])) {
      v[i] = i == P_FLOOR_BREAKAWAY ? 1.0 : 0.01;
      continue;
    }
    if (in_range(&PARAMETER[i], text, &v[i], "")) return -1;
  }
  return 0;
}

// theta_m = (c1 + c2 s) theta_f within the contact at full slip (checked, as presets.py does,
// after every single parameter, the grid's cell included)
static int check_wong(const Soil* s) {
  if (s->c1 + s->c2 <= 1.0) return 0;
  mju_warning("rover_sim.soil: wong_c1 + wong_c2 must be at most 1 (theta_m within the "
              "contact at full slip), got %g", s->c1 + s->c2);
  return -1;
}

static int read_soil(const mjModel* m, int instance, Soil* s) {
  double v[NPARAMETER];
  if (read_parameters(m, instance, v)) return -1;
  s->n = v[P_BEKKER_N];
  s->kc = v[P_BEKKER_KC];
  s->kphi = v[P_BEKKER_KPHI];
  s->c = v[P_COHESION];
  double phi = v[P_FRICTION_ANGLE] * M_PI / 180.0;
  s->K = v[P_SHEAR_MODULUS];
  s->c1 = v[P_WONG_C1];
  s->c2 = v[P_WONG_C2];
  s->Ky = v[P_LATERAL_MODULUS];
  s->rho_g = v[P_DENSITY] * 9.81;
  s->Kr = v[P_HUMP_RESIDUAL];
  s->Kw = v[P_HUMP_PEAK];
  s->compaction_m = v[P_COMPACTION];
  s->initial_compaction = v[P_INITIAL_COMPACTION];
  s->Ke = v[P_ELASTIC_MODULUS];
  s->damping = v[P_DAMPING];
  s->v_roll = v[P_ROLLING_SPEED];
  s->breakaway = v[P_FLOOR_BREAKAWAY];
  s->inv_v_stribeck = 1.0 / v[P_FLOOR_STRIBECK];
  s->tanphi = tan(phi);
  s->A_hump = 1.0 / (s->Kr * (1.0 - exp(-1.0))) - 1.0;
  // Ishigami 2007 bulldozing (Hegedus): X_c = 45 deg - phi/2.
  double xc = M_PI / 4 - phi / 2, cot_xc = 1.0 / tan(xc);
  s->D1 = cot_xc + tan(xc + phi);
  s->D2 = phi > 0 ? cot_xc + cot_xc * cot_xc * tan(phi) : cot_xc;
  s->bull_c = s->D1 * s->c;
  s->bull_h2 = 0.5 * s->D1 * s->D2 * s->rho_g;
  s->inv_K = 1.0 / s->K;
  s->inv_Kw = 1.0 / s->Kw;
  s->inv_Ky = 1.0 / s->Ky;
  s->inv_Kwy = s->K / (s->Kw * s->Ky);  // the lateral hump peaks at Kw Ky / K
  s->inv_compaction = 1.0 / s->compaction_m;
  s->inv_Ke = 1.0 / s->Ke;
  s->inv_v_roll = 1.0 / s->v_roll;
  return 0;
}

static int read_wheels(const mjModel* m, int instance, Plugin* p) {
  char wb[1024], gb[1024], *wn[MAX_WHEELS + 1], *gn[MAX_WHEELS + 1];
  int nw = cfg_words(m, instance, "wheels", wb, sizeof(wb), wn, MAX_WHEELS + 1);
  int ng = cfg_words(m, instance, "wheel_geoms", gb, sizeof(gb), gn, MAX_WHEELS + 1);
  if (nw <= 0 || nw > MAX_WHEELS || ng != nw) {
    mju_warning("rover_sim.soil: 'wheels' and 'wheel_geoms' must name 1-%d bodies and their "
                "tyre geoms", MAX_WHEELS);
    return -1;
  }
  p->nwheel = nw;
  for (int w = 0; w < nw; w++) {
    int body = mj_name2id(m, mjOBJ_BODY, wn[w]), geom = mj_name2id(m, mjOBJ_GEOM, gn[w]);
    if (body < 0 || geom < 0 || m->body_jntnum[body] < 1 ||
        m->jnt_type[m->body_jntadr[body]] != mjJNT_HINGE || m->geom_type[geom] != mjGEOM_CYLINDER ||
        !(m->geom_size[3 * geom] > 0) || !(m->geom_size[3 * geom + 1] > 0)) {
      mju_warning("rover_sim.soil: wheel '%s' needs a hinge and a cylinder tyre geom '%s'",
                  wn[w], gn[w]);
      return -1;
    }
    p->wheel[w].body = body;
    p->wheel[w].jnt = m->body_jntadr[body];
    p->wheel[w].geom = geom;
    p->wheel[w].r = m->geom_size[3 * geom];
    p->wheel[w].b = 2 * m->geom_size[3 * geom + 1];
    p->wheel[w].inv_r = 1.0 / p->wheel[w].r;
  }
  return 0;
}

// the heightfield's value at column / row coordinates (cx, cy), bilinear, clamped to its nodes
static double hfield_at(const float* data, int nrow, int ncol, double cx, double cy) {
  cx = cx > 0 ? (cx < ncol - 1.000001 ? cx : ncol - 1.000001) : 0;
  cy = cy > 0 ? (cy < nrow - 1.000001 ? cy : nrow - 1.000001) : 0;
  int c0 = (int)cx, r0 = (int)cy;
  double fx = cx - c0, fy = cy - r0;
  const float* a = data + r0 * ncol + c0;
  return (1 - fy) * ((1 - fx) * a[0] + fx * a[1]) + fy * ((1 - fx) * a[ncol] + fx * a[ncol + 1]);
}

// the initial surface at the grid nodes: the heightfield geom's surface, bilinear
static int read_surface(const mjModel* m, int instance, Plugin* p) {
  const char* name = mj_getPluginConfig(m, instance, "hfield_geom");
  int g = name ? mj_name2id(m, mjOBJ_GEOM, name) : -1;
  int hf = g >= 0 && m->geom_type[g] == mjGEOM_HFIELD ? m->geom_dataid[g] : -1;
  if (hf < 0 || m->hfield_nrow[hf] < 2 || m->hfield_ncol[hf] < 2) {
    mju_warning("rover_sim.soil: hfield_geom '%s' is not a heightfield geom of 2 x 2 nodes or "
                "more", name ? name : "");
    return -1;
  }
  int nrow = m->hfield_nrow[hf], ncol = m->hfield_ncol[hf];
  const mjtNum* size = m->hfield_size + 4 * hf;
  const float* data = m->hfield_data + m->hfield_adr[hf];
  const mjtNum* gp = m->geom_pos + 3 * g;
  p->h0 = (double*)malloc(sizeof(double) * p->nx * p->ny);
  if (!p->h0) return -1;
  for (int j = 0; j < p->ny; j++) {
    for (int i = 0; i < p->nx; i++) {
      double x = p->x0 + i * p->cell - gp[0], y = p->y0 + j * p->cell - gp[1];
      double cx = (x + size[0]) / (2 * size[0]) * (ncol - 1);
      double cy = (y + size[1]) / (2 * size[1]) * (nrow - 1);
      p->h0[j * p->nx + i] = gp[2] + hfield_at(data, nrow, ncol, cx, cy) * size[2];
    }
  }
  return 0;
}

//---------------------------------- callbacks -----------------------------------------------------

static int soil_nstate(const mjModel* m, int instance) {
  Grid grid;
  int nw = wheel_count(m, instance);
  if (nw <= 0 || read_grid(m, instance, &grid, 1)) return 0;  // init reports the error
  return NSTATE_WHEEL * nw + grid.nx * grid.ny;
}

static int soil_nsensordata(const mjModel* m, int instance, int sensor_id) {
  (void)sensor_id;
  int nw = wheel_count(m, instance);
  return nw > 0 ? NSENSOR_WHEEL * nw : 0;
}

static int soil_init(const mjModel* m, mjData* d, int instance) {
  Plugin* p = (Plugin*)calloc(1, sizeof(Plugin));
  if (!p) return -1;
  Grid g;
  if (read_wheels(m, instance, p) || read_soil(m, instance, &p->soil) ||
      read_grid(m, instance, &g, 0) || check_wong(&p->soil) ||
      cfg_number(m, instance, "floor_z", &p->floor_z)) {
    free(p);
    return -1;
  }
  p->x0 = g.x0;
  p->y0 = g.y0;
  p->nx = g.nx;
  p->ny = g.ny;
  p->cell = g.cell;
  p->inv_cell = 1.0 / p->cell;
  if (read_surface(m, instance, p)) {
    free(p->h0);
    free(p);
    return -1;
  }
  for (int w = 0; w < p->nwheel; w++) {
    p->wheel[w].k = p->soil.kc / p->wheel[w].b + p->soil.kphi;
  }
  make_tables(p);
  d->plugin_data[instance] = (uintptr_t)p;
  return 0;
}

static void soil_destroy(mjData* d, int instance) {
  Plugin* p = (Plugin*)d->plugin_data[instance];
  if (p) free(p->h0);
  free(p);
  d->plugin_data[instance] = 0;
}

static void soil_reset(const mjModel* m, mjtNum* state, void* data, int instance) {
  Plugin* p = (Plugin*)data;
  mju_zero(state, m->plugin_statenum[instance]);
  if (p) p->warned = 0;
  for (int w = 0; p && w < p->nwheel; w++) state[NSTATE_WHEEL * w + ST_DIRECTION] = 1.0;
}

static void soil_compute(const mjModel* m, mjData* d, int instance, int capability) {
  Plugin* p = (Plugin*)d->plugin_data[instance];
  const mjtNum* state = d->plugin_state + m->plugin_stateadr[instance];
  if (capability & mjPLUGIN_PASSIVE) {
    const double* zp = state + NSTATE_WHEEL * p->nwheel;
    for (int w = 0; w < p->nwheel; w++) wheel_forces(m, d, p, w, zp, state + NSTATE_WHEEL * w);
  }
  if (capability & mjPLUGIN_SENSOR) {
    for (int i = 0; i < m->nsensor; i++) {
      if (m->sensor_type[i] != mjSENS_PLUGIN || m->sensor_plugin[i] != instance) continue;
      mjtNum* out = d->sensordata + m->sensor_adr[i];
      for (int w = 0; w < p->nwheel; w++) {
        memcpy(out + NSENSOR_WHEEL * w, p->wo[w].out, sizeof(double) * NSENSOR_WHEEL);
      }
    }
  }
}

//---------------------------------- the state's advance -------------------------------------------

// the relaxing slip state x: dx/dt = (rate - |speed| x) / L, exact over one step
static double relax(double x, double rate, double speed, double L, double dt) {
  double a = fabs(speed) / L;
  if (a * dt > 1e-9) {
    double target = rate / fabs(speed);
    x = target + (x - target) * fexp(-a * dt);
  } else {
    x += dt * rate / L;
  }
  return x > U_MAX ? U_MAX : (x < -U_MAX ? -U_MAX : x);
}

// an index bound g (a whole number, or far off the grid, or NaN) held within [-1, n]
static inline int node_index(double g, int n) {
  return g > -1 ? (g < n ? (int)g : n) : -1;
}

// the rut: nodes within the tyre's width near the bottom point take the rim's depth
static void press_rut(Plugin* p, double* zp, const WheelOut* o, double half_b) {
  // the footprint strip: +-cell/2 along the travel, +-half_b across, as an axis-aligned box
  double sx = fabs(o->ex[0]) * 0.5 * p->cell + fabs(o->ex[1]) * half_b;
  double sy = fabs(o->ex[1]) * 0.5 * p->cell + fabs(o->ex[0]) * half_b;
  int i0 = node_index(ceil((o->bottom[0] - sx - p->x0) * p->inv_cell), p->nx);
  int i1 = node_index(floor((o->bottom[0] + sx - p->x0) * p->inv_cell), p->nx);
  int j0 = node_index(ceil((o->bottom[1] - sy - p->y0) * p->inv_cell), p->ny);
  int j1 = node_index(floor((o->bottom[1] + sy - p->y0) * p->inv_cell), p->ny);
  i0 = i0 < 0 ? 0 : i0;
  j0 = j0 < 0 ? 0 : j0;
  i1 = i1 > p->nx - 1 ? p->nx - 1 : i1;
  j1 = j1 > p->ny - 1 ? p->ny - 1 : j1;
  for (int j = j0; j <= j1; j++) {
    for (int i = i0; i <= i1; i++) {
      double dx = p->x0 + i * p->cell - o->bottom[0], dy = p->y0 + j * p->cell - o->bottom[1];
      double along = dx * o->ex[0] + dy * o->ex[1], across = -dx * o->ex[1] + dy * o->ex[0];
      if (fabs(along) > 0.5 * p->cell || fabs(across) > half_b) continue;
      int n = j * p->nx + i;
      double depth = p->h0[n] - o->bottom[2] - o->rebound, floor_depth = p->h0[n] - p->floor_z;
      if (depth > floor_depth) depth = floor_depth;
      if (depth > zp[n]) zp[n] = depth;
    }
  }
}

// after a refused wheel: rut depths on record that are not finite (or beyond mjMAXVAL) become
// fresh sand, so that no wheel is refused for them again
static void repair_ruts(double* zp, int n) {
  for (int i = 0; i < n; i++) {
    if (!(fabs(zp[i]) <= mjMAXVAL)) zp[i] = 0;
  }
}

// A wheel's slip velocities at the step's new velocities. The plugin advances after MuJoCo has
// advanced qvel, so cvel = the sum of cdof qvel over the body's dof chain (cdof of the step's
// start, as semi-implicit Euler takes the Jacobian) gives them. Relaxing the slips with these
// rather than the start velocities makes (slip state, velocity) one semi-implicit Euler step, as
// MuJoCo's own (position, velocity) is; relaxed with the start velocities it was explicit Euler,
// whose shear spring-and-mass oscillation gains energy at a rate growing with the step (winding
// path on 0.3 m of sand, seeds 1-3: S 0.0208 at 0.5 ms and 0.0253 at 5 ms before, 0.0212 after;
// models/pioneer_at/README.md, "Convergence in the physics step").
static void slip_velocities_now(const mjModel* m, const mjData* d, const Plugin* p, int w,
                                const WheelOut* o, double* slip_vel, double* rim_speed,
                                double* lat_vel) {
  int b = p->wheel[w].body;
  double cv[6] = {0, 0, 0, 0, 0, 0};
  while (b > 0 && m->body_dofnum[b] == 0) b = m->body_parentid[b];
  for (int dof = b > 0 ? m->body_dofadr[b] + m->body_dofnum[b] - 1 : -1; dof >= 0;
       dof = m->dof_parentid[dof]) {
    const double* cd = d->cdof + 6 * dof;
    for (int k = 0; k < 6; k++) cv[k] += cd[k] * d->qvel[dof];
  }
  const double* com = d->subtree_com + 3 * m->body_rootid[p->wheel[w].body];
  const double *c = o->centre, *a = o->axle, *ex = o->ex;
  double r[3] = {c[0] - com[0], c[1] - com[1], c[2] - com[2]};
  double lin0 = cv[3] + cv[1] * r[2] - cv[2] * r[1], lin1 = cv[4] + cv[2] * r[0] - cv[0] * r[2];
  double vx = lin0 * ex[0] + lin1 * ex[1], vy = -lin0 * ex[1] + lin1 * ex[0];
  double vr = (cv[0] * a[0] + cv[1] * a[1] + cv[2] * a[2]) * p->wheel[w].r;
  *slip_vel = vr - vx;
  *rim_speed = vr;
  *lat_vel = vy;
}

static void soil_advance(const mjModel* m, mjData* d, int instance) {
  Plugin* p = (Plugin*)d->plugin_data[instance];
  mjtNum* state = d->plugin_state + m->plugin_stateadr[instance];
  double dt = m->opt.timestep, *zp = state + NSTATE_WHEEL * p->nwheel;
  int refused = 0;
  for (int w = 0; w < p->nwheel; w++) {
    mjtNum* st = state + NSTATE_WHEEL * w;
    const WheelOut* o = &p->wo[w];
    // the floor's load for the next step's breakaway (wheel.c): its contacts' solved forces,
    // held while the tyre is off the floor, so that a tyre chattering on it (making and breaking
    // contact every few steps) meets it again with the load of its last contact, not none
    if (p->soil.breakaway > 1.0 && !o->refused) {
      double load = floor_load(m, d, p, w);
      if (load > 0) st[ST_FLOOR_LOAD] = load;
    } else {
      st[ST_FLOOR_LOAD] = 0.0;
    }
    if (!o->contact) {  // in the air (or refused): the next contact starts on unsheared sand
      st[ST_SLIP] = st[ST_LATERAL_SLIP] = st[ST_ENTRY_COS] = 0;
      if (o->refused) {
        st[ST_DIRECTION] = st[ST_DIRECTION] < 0 ? -1.0 : 1.0;  // NaN: forward
        st[ST_REVERSE] = 0;
      }
      refused |= o->refused;
      continue;
    }
    double slip_vel, rim_speed, lat_vel;
    slip_velocities_now(m, d, p, w, o, &slip_vel, &rim_speed, &lat_vel);
    st[ST_ENTRY_COS] = o->entry;
    st[ST_SLIP] = relax(st[ST_SLIP], slip_vel, rim_speed, o->chord, dt);
    st[ST_LATERAL_SLIP] = relax(st[ST_LATERAL_SLIP], lat_vel, rim_speed, o->chord, dt);
    // travel direction: switched once the wheel has gone back against it (the mean of hub and
    // rim speed, integrated) by its contact's half-chord, out of the front it pressed; not on a
    // speed, so that a wheel rocking about standstill keeps its front, whose sinkage and rolling
    // terms would otherwise jump with each swing and pump the chassis (LETE sand: README)
    double along = st[ST_DIRECTION] * 0.5 * (o->hub_speed + o->rim_speed);
    double back = st[ST_REVERSE] - along * dt;
    st[ST_REVERSE] = back > 0 ? back : 0;
    if (back > o->chord) {
      st[ST_DIRECTION] = -st[ST_DIRECTION];
      st[ST_REVERSE] = 0;
    }
    press_rut(p, zp, o, 0.5 * p->wheel[w].b);
  }
  if (refused) repair_ruts(zp, p->nx * p->ny);
}

//---------------------------------- the layout, for the tests -------------------------------------

// The plugin's slot and parameter lists as compiled, read through ctypes by tests/test_soil.py to
// compare with attach.py's and presets.py's names: the i-th name, NULL past the last.
#define SLOT_NAME(id, name) name,
static const char* STATE_NAMES[NSTATE_WHEEL] = {WHEEL_STATE_SLOTS(SLOT_NAME)};
static const char* SENSOR_NAMES[NSENSOR_WHEEL] = {SENSOR_SLOTS(SLOT_NAME)};

const char* rover_soil_state_name(int i) {
  return i >= 0 && i < NSTATE_WHEEL ? STATE_NAMES[i] : NULL;
}

const char* rover_soil_sensor_name(int i) {
  return i >= 0 && i < NSENSOR_WHEEL ? SENSOR_NAMES[i] : NULL;
}

// the i-th parameter the plugin checks (the soil's attributes, then the grid's cell as
// rut_cell_m), its unit, range and open ends written through the pointers
const char* rover_soil_parameter(int i, const char** unit, double* low, double* high,
                                 int* low_open, int* high_open) {
  const Range* r = i >= 0 && i < NPARAMETER ? &PARAMETER[i] : i == NPARAMETER ? &CELL : NULL;
  if (!r) return NULL;
  *unit = r->unit;
  *low = r->low;
  *high = r->high;
  *low_open = r->low_open;
  *high_open = r->high_open;
  return r->name;
}

mjPLUGIN_LIB_INIT(rover_sim_soil) {
  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = "rover_sim.soil";
  plugin.capabilityflags = mjPLUGIN_PASSIVE | mjPLUGIN_SENSOR;
  plugin.needstage = mjSTAGE_VEL;
  plugin.nattribute = sizeof(ATTRIBUTES) / sizeof(ATTRIBUTES[0]);
  plugin.attributes = ATTRIBUTES;
  plugin.nstate = soil_nstate;
  plugin.nsensordata = soil_nsensordata;
  plugin.init = soil_init;
  plugin.destroy = soil_destroy;
  plugin.reset = soil_reset;
  plugin.compute = soil_compute;
  plugin.advance = soil_advance;
  mjp_registerPlugin(&plugin);
}
