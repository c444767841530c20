// rover_sim.soil -- the terramechanics of one rigid wheel on the sand (the equations: soil.c's
// header): its frame and motion, the entry angle on the rutted surface, the stresses over the
// contact arc, and the wrench they make.
//
// A wheel whose pose, velocity or plugin state is not finite (or beyond MuJoCo's mjMAXVAL, the
// bound of its own qpos / qvel check) gets no soil force and a MuJoCo warning: nothing non-finite
// reaches a grid index, a table index or the forces.

#include <math.h>
#include <string.h>

#include <mujoco/mujoco.h>

#include "soil.h"
#include "soil_math.h"

static const double GL_X[NQ] = {0.11270166537925831, 0.5, 0.88729833462074169};
static const double GL_W[NQ] = {5.0 / 18, 8.0 / 18, 5.0 / 18};

//---------------------------------- the surface ---------------------------------------------------

// v clamped to [0, hi]; NaN gives 0 (a grid index is never taken of a NaN)
static inline double clamp_index(double v, double hi) {
  return v > 0 ? (v < hi ? v : hi) : 0;
}

// bilinear values of the initial surface h0 and of grid zp at world (x, y), clamped to the grid
static inline void grids_at(const Plugin* p, const double* zp, double x, double y, double* h0,
                            double* z) {
  double gx = clamp_index((x - p->x0) * p->inv_cell, p->nx - 1.000001);
  double gy = clamp_index((y - p->y0) * p->inv_cell, p->ny - 1.000001);
  int i = (int)gx, j = (int)gy, n = j * p->nx + i;
  double fx = gx - i, fy = gy - j;
  double w00 = (1 - fx) * (1 - fy), w10 = fx * (1 - fy), w01 = (1 - fx) * fy, w11 = fx * fy;
  const double *a = p->h0 + n, *b = zp + n;
  *h0 = w00 * a[0] + w10 * a[1] + w01 * a[p->nx] + w11 * a[p->nx + 1];
  *z = w00 * b[0] + w10 * b[1] + w01 * b[p->nx] + w11 * b[p->nx + 1];
}

// the surface (m) and plastic sinkage on record (m) under the tyre's mid-plane at a point
static inline void surface(const Plugin* p, const double* zp, const double pt[2], double* h,
                           double* z) {
  double h0;
  grids_at(p, zp, pt[0], pt[1], &h0, z);
  *h = h0 - *z;
}

//---------------------------------- the shear curves ----------------------------------------------

// a tabulated shear curve at x = |j| / modulus >= 0, linear between nodes (error < 1e-5 for
// Janosi, 7e-5 for the hump); from SHEAR_X_MAX on (and for NaN) its last node
static inline double table_at(const double* t, double x) {
  if (!(x < SHEAR_X_MAX)) return t[SHEAR_TABLE];
  double g = x * (1.0 / SHEAR_STEP);
  int k = (int)g;
  return t[k] + (g - k) * (t[k + 1] - t[k]);
}

// the shear law: tau / tau_max for displacement j (signed), Janosi with modulus K blended with
// the hump curve with peak displacement Kw by the compaction degree comp
static inline double shear_fraction(const Plugin* p, double j, double inv_K, double inv_Kw,
                                    double comp) {
  double a = fabs(j), f = 0;
  if (comp < 1.0) f = (1.0 - comp) * table_at(p->janosi, a * inv_K);
  if (comp > 0.0) f += comp * table_at(p->hump, a * inv_Kw);
  return j < 0 ? -f : f;
}

void make_tables(Plugin* p) {
  const Soil* s = &p->soil;
  for (int k = 0; k <= SHEAR_TABLE + 1; k++) {
    double x = k * SHEAR_STEP, e = exp(-x);
    p->janosi[k] = 1.0 - e;
    p->hump[k] = s->Kr * (1.0 + s->A_hump * exp(1.0 - x)) * (1.0 - e);  // Wong's type C
  }
}

// sin and cos of the Gauss nodes of [lo, hi] (0 <= lo <= hi <= theta_f <= 1.541 rad, inside
// fsincos's accurate range): the nodes are symmetric about the centre, so two polynomial
// evaluations and the angle-addition formulas give all three
static inline void region_nodes(double lo, double hi, double sn[NQ], double cs[NQ]) {
  double sc, cc, so, co;
  fsincos(0.5 * (lo + hi), &sc, &cc);
  fsincos((0.5 - GL_X[0]) * (hi - lo), &so, &co);
  sn[0] = sc * co - cc * so;
  cs[0] = cc * co + sc * so;
  sn[1] = sc;
  cs[1] = cc;
  sn[2] = sc * co + cc * so;
  cs[2] = cc * co - sc * so;
}

//---------------------------------- the body's motion and the wrench ------------------------------

// the world-frame angular velocity of a body and the linear velocity of a point on it, from
// MuJoCo's com-based velocities (cvel is about the subtree centre of mass of the body's root)
static inline void body_velocity(const mjModel* m, const mjData* d, int body, const double p[3],
                                 double ang[3], double lin[3]) {
  const double* cv = d->cvel + 6 * body;
  const double* com = d->subtree_com + 3 * m->body_rootid[body];
  double r[3] = {p[0] - com[0], p[1] - com[1], p[2] - com[2]};
  ang[0] = cv[0];
  ang[1] = cv[1];
  ang[2] = cv[2];
  lin[0] = cv[3] + cv[1] * r[2] - cv[2] * r[1];
  lin[1] = cv[4] + cv[2] * r[0] - cv[0] * r[2];
  lin[2] = cv[5] + cv[0] * r[1] - cv[1] * r[0];
}

// qfrc_passive += J^T (force, torque) for a force at point p on body: the dot products of the
// wrench (about the root's subtree com) with the motion axes cdof of the body's dof chain, what
// mj_applyFT computes, without forming the Jacobian
static inline void apply_wrench(const mjModel* m, mjData* d, int body, const double f[3],
                                const double t[3], const double p[3]) {
  const double* com = d->subtree_com + 3 * m->body_rootid[body];
  double r[3] = {p[0] - com[0], p[1] - com[1], p[2] - com[2]};
  double tq[3] = {t[0] + r[1] * f[2] - r[2] * f[1], t[1] + r[2] * f[0] - r[0] * f[2],
                  t[2] + r[0] * f[1] - r[1] * f[0]};
  int b = body;
  while (b > 0 && m->body_dofnum[b] == 0) b = m->body_parentid[b];
  for (int dof = b > 0 ? m->body_dofadr[b] + m->body_dofnum[b] - 1 : -1; dof >= 0;
       dof = m->dof_parentid[dof]) {
    const double* cd = d->cdof + 6 * dof;
    d->qfrc_passive[dof] += cd[0] * tq[0] + cd[1] * tq[1] + cd[2] * tq[2] +
                            cd[3] * f[0] + cd[4] * f[1] + cd[5] * f[2];
  }
}

//---------------------------------- one wheel -----------------------------------------------------

typedef struct {        // a wheel's pose and motion in its travel frame
  const double* c;      // the wheel's centre (world), m
  double a[3];          // the axle (world, unit)
  double ex[3], ey[3];  // forward for rolling about +a (a x e_z) and left, horizontal
  double fwd[3];        // forward in the travel direction
  double dir;           // the travel direction (state), +1 or -1
  double vx, vy, vz;    // the centre's velocity along ex, ey and up, m/s
  double vr;            // the rim speed, m/s
} Frame;

typedef struct {        // the contact arc: entry angle, maximum-stress angle, slips, sand
  double cos_f, sin_f, tf, tm;  // theta_f (cosine, sine, rad) and theta_m, rad
  double u, q;                  // relaxed longitudinal and lateral slip (travel frame)
  double w_roll, w_comp, comp, zpn;  // rolling weights (shear, compaction), compaction degree,
                                     // plastic sinkage (m)
} Arc;

typedef struct {        // the stresses integrated over the arc (before the wheel's r b factors)
  double fz, fx, tq, fy, fb;    // normal, longitudinal, torque, lateral shear, bulldozing
  double sig_front;             // the normal stress at the deepest front node, Pa
} Stress;

enum { FRAME_OK, NO_CONTACT, BAD_POSITION, BAD_VELOCITY, BAD_STATE };

// every x[i] finite and within mjMAXVAL (MuJoCo's bound of a sane qpos, qvel)
static inline int sane(const double* x, int n) {
  for (int i = 0; i < n; i++) {
    if (!(fabs(x[i]) <= mjMAXVAL)) return 0;
  }
  return 1;
}

// the wheel's frame and motion: FRAME_OK, NO_CONTACT (a vertical axle) or what is not sane
static int wheel_frame(const mjModel* m, const mjData* d, const Wheel* wh, const double* st,
                       Frame* f) {
  const double* R = d->xmat + 9 * wh->body;
  const double* al = m->jnt_axis + 3 * wh->jnt;
  f->c = d->xpos + 3 * wh->body;
  f->a[0] = R[0] * al[0] + R[1] * al[1] + R[2] * al[2];
  f->a[1] = R[3] * al[0] + R[4] * al[1] + R[5] * al[2];
  f->a[2] = R[6] * al[0] + R[7] * al[1] + R[8] * al[2];
  if (!sane(f->c, 3) || !sane(f->a, 3)) return BAD_POSITION;
  if (!sane(st, NSTATE_WHEEL)) return BAD_STATE;
  double norm = sqrt(f->a[1] * f->a[1] + f->a[0] * f->a[0]);
  if (norm < 1e-6) return NO_CONTACT;  // the axle is vertical: no rolling contact
  norm = 1.0 / norm;
  f->ex[0] = f->a[1] * norm;
  f->ex[1] = -f->a[0] * norm;
  f->ex[2] = 0.0;
  f->ey[0] = -f->ex[1];
  f->ey[1] = f->ex[0];
  f->ey[2] = 0.0;
  double ang[3], lin[3];
  body_velocity(m, d, wh->body, f->c, ang, lin);
  if (!sane(ang, 3) || !sane(lin, 3)) return BAD_VELOCITY;
  f->vx = lin[0] * f->ex[0] + lin[1] * f->ex[1];
  f->vy = lin[0] * f->ey[0] + lin[1] * f->ey[1];
  f->vz = lin[2];
  f->vr = (ang[0] * f->a[0] + ang[1] * f->a[1] + ang[2] * f->a[2]) * wh->r;
  f->dir = st[ST_DIRECTION] >= 0 ? 1.0 : -1.0;
  f->fwd[0] = f->dir * f->ex[0];
  f->fwd[1] = f->dir * f->ex[1];
  f->fwd[2] = 0.0;
  return FRAME_OK;
}

// The entry angle's cosine: where the rim meets the surface ahead. Fixed-point steps
// theta <- acos((z_c - h(x_c + r sin theta)) / r) from the last step's entry angle (0.5 rad
// at first contact): the surface at the bottom is the wheel's own rut, never a start.
// *zpf: the plastic sinkage on record there. NO_CONTACT (cosine >= 1), BAD_STATE (a rut depth
// on record that is not sane) or FRAME_OK.
static int entry_angle(const Plugin* p, const double* zp, const Wheel* wh, const Frame* f,
                       const double* st, double* cos_entry, double* zpf) {
  double h, pt[2], sin_f, cos_f = st[ST_ENTRY_COS] > 0 ? st[ST_ENTRY_COS] : 0.8776;  // cos 0.5
  for (int it = 0; it < 2; it++) {
    cos_f = cos_f > 0.999 ? 0.999 : (cos_f < 0.03 ? 0.03 : cos_f);
    sin_f = sqrt(1 - cos_f * cos_f);
    pt[0] = f->c[0] + wh->r * sin_f * f->fwd[0];
    pt[1] = f->c[1] + wh->r * sin_f * f->fwd[1];
    surface(p, zp, pt, &h, zpf);
    if (!(fabs(*zpf) <= mjMAXVAL)) return BAD_STATE;
    cos_f = (f->c[2] - h) * wh->inv_r;
  }
  *cos_entry = cos_f;
  return cos_f >= 1.0 ? NO_CONTACT : FRAME_OK;
}

// the arc of a wheel in contact: theta_f from the entry cosine, theta_m = (c1 + c2 s) theta_f
// within [0, theta_f] with Wong's slip s (u driving, u / (1 - u) braking), the rolling weight
// tanh(V / v_roll) and the compaction degree of the sand on record
static void contact_arc(const Soil* s, const Frame* f, const double* st, double cos_f,
                        double zpf, Arc* arc) {
  arc->cos_f = cos_f < 0.03 ? 0.03 : cos_f;
  arc->sin_f = sqrt(1 - arc->cos_f * arc->cos_f);
  arc->tf = fatan2_pos(arc->sin_f, arc->cos_f);  // acos(cos_f) to 2e-6 rad
  arc->u = f->dir * st[ST_SLIP];
  arc->q = st[ST_LATERAL_SLIP];
  // rolling counts in the travel direction only (hub or rim): a wheel moving against it (rocking
  // about standstill, or backing out of its front) gets no rolling terms, and the compaction
  // resistance, a force on the hub, weighs the hub's own progress, so that it never pushes the
  // hub along its motion (with |v_x| and |omega r| both did: the standing Pioneer on LETE sand
  // gained 0.9 J per wheel in 3 s from it and kept bouncing; README, "Known defects")
  double ahead = f->dir * f->vx, V = fmax(fmax(ahead, f->dir * f->vr), 0.0);
  arc->w_roll = 1.0 - 2.0 / (fexp(2.0 * V * s->inv_v_roll) + 1.0);  // tanh(V / v_roll)
  arc->w_comp = ahead > 0 ? 1.0 - 2.0 / (fexp(2.0 * ahead * s->inv_v_roll) + 1.0) : 0.0;
  double u = arc->u, slip = u >= 0 ? (u < 1 ? u : 1) : u / (1 - u);
  double tm = (s->c1 + s->c2 * slip) * arc->tf;
  arc->tm = tm > 0 ? (tm < arc->tf ? tm : arc->tf) : 0;
  double comp = s->initial_compaction + zpf * s->inv_compaction;
  arc->comp = comp < 0 ? 0 : (comp > 1 ? 1 : comp);
  arc->zpn = zpf > 0 ? zpf : 0;
}

// Gauss-Legendre over the front region (theta_m..theta_f, at the local sinkage
// z' = r (cos theta - cos theta_f)) and the rear region (0..theta_m, mapped onto the front)
static void integrate_arc(const Plugin* p, const Wheel* wh, const Arc* arc, Stress* out) {
  const Soil* s = &p->soil;
  double r = wh->r, k = wh->k, cos_f = arc->cos_f, tf = arc->tf, tm = arc->tm;
  double sig[NQ], sns[2][NQ], css[2][NQ], fz = 0, fx = 0, tq = 0, fy = 0, fb = 0;
  region_nodes(tm, tf, sns[0], css[0]);
  region_nodes(0.0, tm, sns[1], css[1]);
  for (int i = 0; i < NQ; i++) {
    double zl = r * (css[0][i] - cos_f);
    double se = s->Ke * zl, sb = k * fpow(arc->zpn + zl, s->n);
    sig[i] = zl > 0 ? (se < sb ? se : sb) : 0;
  }
  for (int region = 0; region < 2; region++) {
    double lo = region ? 0.0 : tm, hi = region ? tm : tf, span = hi - lo;
    for (int i = 0; i < NQ; i++) {
      double th = lo + GL_X[i] * span, wt = GL_W[i] * span;
      double sn = sns[region][i], cs = css[region][i];
      double sigma = region ? sig[NQ - 1 - i] : sig[i];
      double tmax = s->c + sigma * s->tanphi;
      double chord = r * (arc->sin_f - sn);
      double jx = arc->w_roll * (r * (tf - th) - chord) + arc->u * chord;
      double jy = -arc->q * r * (tf - th);
      double tx = tmax * shear_fraction(p, jx, s->inv_K, s->inv_Kw, arc->comp);
      double ty = tmax * shear_fraction(p, jy, s->inv_Ky, s->inv_Kwy, arc->comp);
      fz += wt * (sigma * cs + tx * sn);
      fx += wt * (tx * cs - arc->w_comp * sigma * sn);
      tq += wt * tx;
      fy += wt * ty;
      double hl = r * (cs - cos_f);  // local sinkage: the height of the side wall
      if (hl > 0) fb += wt * (s->bull_c + s->bull_h2 * hl) * hl * (r - hl * cs);
    }
  }
  *out = (Stress){fz, fx, tq, fy, fb, sig[0]};
}

// the wheel's wrench from the integrated stresses: normal load with the patch's damping,
// longitudinal force, soil torque, lateral shear less the side berm, acting at the patch
static void push_wheel(const mjModel* m, mjData* d, const Plugin* p, const Wheel* wh,
                       const Frame* f, const Arc* arc, Stress* st) {
  const Soil* s = &p->soil;
  double r = wh->r, b = wh->b, z = r * (1 - arc->cos_f), q = arc->q;
  double area = b * r * arc->sin_f;
  st->fz = r * b * st->fz - s->damping * area * f->vz;
  if (st->fz < 0) st->fz = 0;
  st->fx *= r * b;
  st->tq *= r * r * b;
  st->fy = r * b * st->fy - st->fb * q / sqrt(q * q + 4e-4);  // the berm opposes the lateral slip
  double force[3], torque[3], pos[3], dir = f->dir, fx = st->fx, fy = st->fy, tq = st->tq;
  for (int i = 0; i < 3; i++) {
    double down = i == 2 ? 1.0 : 0.0;
    force[i] = dir * fx * f->ex[i] + fy * f->ey[i] + st->fz * down;
    pos[i] = f->c[i] - (r - z / 2) * down;  // the lateral force acts on the patch
  }
  double arm[3] = {pos[0] - f->c[0], pos[1] - f->c[1], pos[2] - f->c[2]};
  double lat[3] = {fy * f->ey[0], fy * f->ey[1], 0.0};
  torque[0] = -dir * tq * f->a[0] + arm[1] * lat[2] - arm[2] * lat[1];
  torque[1] = -dir * tq * f->a[1] + arm[2] * lat[0] - arm[0] * lat[2];
  torque[2] = -dir * tq * f->a[2] + arm[0] * lat[1] - arm[1] * lat[0];
  apply_wrench(m, d, wh->body, force, torque, f->c);
}

// the read-outs of a wheel in contact: the sensor's columns and what advance needs
static void record(const Soil* s, const Wheel* wh, const Frame* f, const Arc* arc,
                   const Stress* st, WheelOut* o) {
  double r = wh->r, vr = f->vr, vx = f->vx, dir = f->dir;
  double slip_den = fmax(fmax(fabs(vr), fabs(vx)), 1e-3);
  o->out[SE_LOAD] = st->fz;
  o->out[SE_FX] = dir * st->fx;
  o->out[SE_FY] = st->fy;
  o->out[SE_TORQUE] = -dir * st->tq;
  o->out[SE_SINKAGE] = r * (1 - arc->cos_f);
  o->out[SE_SLIP] = (vr - vx) / slip_den;
  o->out[SE_SLIP_ANGLE] = fatan2_pos(f->vy, fabs(vx) > 1e-3 ? fabs(vx) : 1e-3);
  o->bottom[0] = f->c[0];
  o->bottom[1] = f->c[1];
  o->bottom[2] = f->c[2] - r;
  for (int i = 0; i < 3; i++) o->ex[i] = f->ex[i];
  o->rebound = st->sig_front * s->inv_Ke;  // the deepest front node's pressure, relieved
  for (int i = 0; i < 3; i++) {
    o->centre[i] = f->c[i];
    o->axle[i] = f->a[i];
  }
  o->rim_speed = vr;
  o->hub_speed = vx;
  o->chord = fmax(r * arc->sin_f, 0.01);
  o->entry = arc->cos_f;
  o->contact = 1;
}

// a wheel whose state is not sane: no force, its states restart (soil_advance), and a warning:
// MuJoCo's counted bad-qpos / bad-qvel warning at the wheel's dof, and once per mjData the
// plugin's own, naming the wheel
static void refuse(const mjModel* m, mjData* d, Plugin* p, int w, int why) {
  const Wheel* wh = &p->wheel[w];
  int dof = m->jnt_dofadr[wh->jnt];
  if (why == BAD_POSITION) mj_warning(d, mjWARN_BADQPOS, dof);
  if (why == BAD_VELOCITY) mj_warning(d, mjWARN_BADQVEL, dof);
  p->wo[w].refused = 1;
  if (p->warned) return;
  p->warned = 1;
  const char* name = mj_id2name(m, mjOBJ_BODY, wh->body);
  const char* what = why == BAD_POSITION ? "position" : why == BAD_VELOCITY ? "velocity" :
                     "soil state (slip, travel direction, entry angle or rut depth)";
  mju_warning("rover_sim.soil: wheel '%s' has a non-finite or huge %s at time %g: no soil "
              "force on it", name ? name : "", what, d->time);
}

//---------------------------------- the floor's breakaway -----------------------------------------

// Rubber on a hard floor grips above its sliding friction: the exponential Stribeck law
// mu(v) = mu_k + (mu_s - mu_k) exp(-|v| / v_s) of the friction-model surveys (Olsson, Astrom,
// Canudas de Wit, Gafvert & Lischinsky 1998, Eur. J. Control 4:176-195, eq. 5 with delta = 1;
// Andersson, Soderberg & Bjorklund 2007, Tribol. Int. 40:580-587), v the contact's sliding speed.
// MuJoCo's contact of the tyre (the floor under the sand; the soil carries the tyre on the sand)
// carries the static grip mu_s (its friction, which attach.py gives the tyres when the ratio
// mu_s / mu_k = floor_breakaway_ratio exceeds 1): a constraint, which sticks up to mu_s N and
// slides at mu_s N. While it slides at v, this gives back (mu_s - mu_k)(1 - exp(-|v| / v_s)) N
// along the sliding (tangential) velocity of the contact points, so the sliding friction is mu(v) N:
// mu_s at the breakaway, falling to mu_k (the floor's friction in the MJCF) within a few v_s. N is
// the normal load the tyre's contacts carried in their last step in contact (state floor_load;
// this step's is the constraint solver's, which runs after the passive forces): one physics step
// late, or the last contact's for a tyre that chatters on the floor.
void floor_breakaway(const mjModel* m, mjData* d, const Plugin* p, int w, const double* st) {
  const Soil* s = &p->soil;
  double load = st[ST_FLOOR_LOAD];
  if (!(s->breakaway > 1.0) || !(load > 0.0 && load <= mjMAXVAL)) return;
  const Wheel* wh = &p->wheel[w];
  double pos[3] = {0, 0, 0}, nrm[3] = {0, 0, 0}, mu_s = 0;
  int n = 0, other = -1;
  for (int i = 0; i < d->ncon; i++) {
    const mjContact* c = d->contact + i;
    if (c->exclude || c->efc_address < 0 || (c->geom[0] != wh->geom && c->geom[1] != wh->geom)) {
      continue;
    }
    double sign = c->geom[0] == wh->geom ? 1.0 : -1.0;  // the normal from the tyre outwards
    for (int k = 0; k < 3; k++) {
      pos[k] += c->pos[k];
      nrm[k] += sign * c->frame[k];
    }
    mu_s += c->friction[0];
    other = c->geom[0] == wh->geom ? c->geom[1] : c->geom[0];
    n++;
  }
  double norm = sqrt(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]);
  if (!n || !(norm > 0)) return;
  for (int k = 0; k < 3; k++) {
    pos[k] /= n;
    nrm[k] /= norm;
  }
  mu_s /= n;
  double ang[3], lin[3], v[3], oang[3], olin[3] = {0, 0, 0};
  body_velocity(m, d, wh->body, pos, ang, lin);
  int ob = other >= 0 ? m->geom_bodyid[other] : 0;
  if (ob > 0) body_velocity(m, d, ob, pos, oang, olin);  // a floor that moves (the world's: at rest)
  for (int k = 0; k < 3; k++) v[k] = lin[k] - olin[k];
  double vn = v[0] * nrm[0] + v[1] * nrm[1] + v[2] * nrm[2];
  for (int k = 0; k < 3; k++) v[k] -= vn * nrm[k];
  double speed = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  if (!(speed > 1e-9) || !(speed <= mjMAXVAL)) return;
  double mu_k = mu_s / s->breakaway;
  double give = (mu_s - mu_k) * (1.0 - fexp(-speed * s->inv_v_stribeck)) * load / speed;
  double force[3] = {give * v[0], give * v[1], give * v[2]}, torque[3] = {0, 0, 0};
  apply_wrench(m, d, wh->body, force, torque, pos);
}

double floor_load(const mjModel* m, const mjData* d, const Plugin* p, int w) {
  int geom = p->wheel[w].geom;
  double total = 0, f[6];
  for (int i = 0; i < d->ncon; i++) {
    const mjContact* c = d->contact + i;
    if (c->exclude || c->efc_address < 0 || (c->geom[0] != geom && c->geom[1] != geom)) continue;
    mj_contactForce(m, d, i, f);
    total += f[0];
  }
  return total > 0 && total <= mjMAXVAL ? total : 0.0;
}

//---------------------------------- the wheel's forces --------------------------------------------

void wheel_forces(const mjModel* m, mjData* d, Plugin* p, int w, const double* zp,
                  const double* st) {
  const Wheel* wh = &p->wheel[w];
  WheelOut* o = &p->wo[w];
  o->contact = 0;
  o->refused = 0;
  memset(o->out, 0, sizeof(o->out));
  Frame f;
  Arc arc;
  Stress stress;
  double cos_f, zpf;
  int verdict = wheel_frame(m, d, wh, st, &f);
  if (verdict == FRAME_OK || verdict == NO_CONTACT) floor_breakaway(m, d, p, w, st);
  if (verdict == FRAME_OK) verdict = entry_angle(p, zp, wh, &f, st, &cos_f, &zpf);
  if (verdict == NO_CONTACT) return;
  if (verdict != FRAME_OK) {
    refuse(m, d, p, w, verdict);
    return;
  }
  contact_arc(&p->soil, &f, st, cos_f, zpf, &arc);
  integrate_arc(p, wh, &arc, &stress);
  push_wheel(m, d, p, wh, &f, &arc, &stress);
  record(&p->soil, wh, &f, &arc, &stress, o);
}
