// rover_sim.firmware's control laws: one servo cycle of the wheel controllers of controllers/,
// in their arithmetic, operation for operation (so that a run with the compiled firmware gives
// the bytes of a run with the numpy one; tests/test_firmware_plugin.py holds them equal):
//
//   pid       controllers/pid.py, PIDController._call_scalar (no derivative filter);
//   ccc, n=4  controllers/ccc.py, CCCController._call_scalar (the paper's three loops);
//   ccc, n>4  controllers/side_ccc.py, SideCoupledController.__call__ (numpy's order kept:
//             a row mean of three is ((0.0 + a0) + a1) + a2, then / 3, numpy's reduction);
//   p2os      controllers/p2os.py, P2OSController.__call__.
//
// Inputs: state[command] (rad/s) and state[sample] (the encoder angles, count 2 pi / CPR, rad);
// output: state[duty] in [-1, 1]. Built with -ffp-contract=off: no fused multiply-adds.

#include <math.h>
#include <string.h>

#include "firmware.h"

static double clip1(double u) { return u > 1.0 ? 1.0 : (u < -1.0 ? -1.0 : u); }

static double max3(double a, double b, double c) {  // Python's max(a, b, c)
  double m = a;
  if (b > m) m = b;
  if (c > m) m = c;
  return m;
}

// numpy's mean of a row of k <= 4 values (numpy 2: add.reduce fills the result with its
// identity 0.0 and adds the values in order, its pairwise sum being sequential below 8 values),
// then divides by k. Not a0 + (a1 + a2), which differs in the last bit where the terms' sizes
// differ (a few encoder counts apart near zero, in the settle: tests/test_firmware_plugin.py).
static double np_mean(const double* a, int k) {
  double sum = 0.0;
  for (int i = 0; i < k; i++) sum += a[i];
  return sum / k;
}

// pid.py _scalar_wheel_terms: v (u without the integral term), e, and the increments d
static void wheel_terms(const Firmware* f, double* s, double* v, double* e, double* d) {
  const double *cmd = s + f->at.command, *theta = s + f->at.sample;
  double *ref = s + f->at.ref, *prev = s + f->at.prev;
  double c_cmd = 1.0 / f->no_load_speed + f->wheel.kd, kd_dt = f->wheel.kd / f->dt;
  if (!s[ST_STARTED]) {
    memcpy(ref, theta, sizeof(double) * (size_t)f->n);
    memcpy(prev, theta, sizeof(double) * (size_t)f->n);
  }
  for (int i = 0; i < f->n; i++) {
    d[i] = theta[i] - prev[i];
    prev[i] = theta[i];
    ref[i] = ref[i] + cmd[i] * f->dt;
    e[i] = ref[i] - theta[i];
    v[i] = cmd[i] * c_cmd + f->wheel.kp * e[i] - kd_dt * d[i];
  }
}

// pid.py _scalar_integrate_and_clip: the integral term, conditional integration, the clip
static void integrate_and_clip(const Firmware* f, double* s, const double* v, const double* e) {
  double *integral = s + f->at.integral, *duty = s + f->at.duty, ki = f->wheel.ki;
  for (int i = 0; i < f->n; i++) {
    double trial = integral[i] + e[i] * f->dt, u = v[i] + ki * trial;
    if (u > 1.0 || u < -1.0) {
      if (u * e[i] > 0.0) {
        u -= ki * (trial - integral[i]);
      } else {
        integral[i] = trial;
      }
      u = clip1(u);
    } else {
      integral[i] = trial;
    }
    duty[i] = u;
  }
}

// ccc.py _scalar_correction: eq. (2) for loop outputs c, the duty added to lf, lb, rf, rb
static void correction(const double* w_a, const double* w_b, const double* c, double* out) {
  double a0 = w_a[0] * c[0], a1 = w_a[1] * c[1], a2 = w_a[2] * c[2];
  double b0 = w_b[0] * c[0], b1 = w_b[1] * c[1], b2 = w_b[2] * c[2];
  out[0] = -(a0 + a2);
  out[1] = b0 - a2;
  out[2] = b2 - a1;
  out[3] = b1 + b2;
}

// ccc.py eq. (1) and the loop outputs: w_a, w_b, c and the trial integrals of the three loops
static void coupling_loops(const Firmware* f, double* s, const double* d, double* w_a,
                           double* w_b, double* c, double* trial) {
  const double* cmd = s + f->at.command;
  double *eps = s + f->at.eps, *eps_integral = s + f->at.eps_integral;
  double c_a[3] = {cmd[0], cmd[2], 0.5 * cmd[0] + 0.5 * cmd[1]};
  double c_b[3] = {cmd[1], cmd[3], 0.5 * cmd[2] + 0.5 * cmd[3]};
  double d_a[3] = {d[0], d[2], 0.5 * d[0] + 0.5 * d[1]};
  double d_b[3] = {d[1], d[3], 0.5 * d[2] + 0.5 * d[3]};
  for (int k = 0; k < 3; k++) {
    const Gains* g = k < 2 ? &f->pair : &f->side;
    double integrate_dt = g->ki > 0.0 ? f->dt : 0.0, kd_dt = g->kd / f->dt;
    double norm = max3(fabs(c_a[k]), fabs(c_b[k]), f->omega_min);
    w_a[k] = c_b[k] / norm;
    w_b[k] = c_a[k] / norm;
    double d_eps = w_a[k] * d_a[k] - w_b[k] * d_b[k];
    eps[k] = eps[k] + d_eps;
    trial[k] = eps_integral[k] + eps[k] * integrate_dt;
    c[k] = g->kp * eps[k] + kd_dt * d_eps + g->ki * trial[k];
  }
}

// ccc.py CCCController._call_scalar
static void ccc4_cycle(const Firmware* f, double* s) {
  double v[4], e[4], d[4], w_a[3], w_b[3], c[3], trial[3], corr[4];
  wheel_terms(f, s, v, e, d);
  coupling_loops(f, s, d, w_a, w_b, c, trial);
  correction(w_a, w_b, c, corr);
  double *integral = s + f->at.integral, *eps_integral = s + f->at.eps_integral;
  int clipped[4];
  for (int i = 0; i < 4; i++) {
    v[i] += corr[i];
    clipped[i] = fabs(v[i] + f->wheel.ki * (integral[i] + e[i] * f->dt)) > 1.0;
  }
  int left = clipped[0] || clipped[1], right = clipped[2] || clipped[3];
  if (!(left || right)) {
    memcpy(eps_integral, trial, sizeof(trial));
  } else {
    int hold[3] = {left, right, 1};
    double held[3] = {0.0, 0.0, 0.0}, undo[4];
    for (int k = 0; k < 3; k++) {
      double ki = k < 2 ? f->pair.ki : f->side.ki;
      if (hold[k]) {
        held[k] = ki * (trial[k] - eps_integral[k]);
      } else {
        eps_integral[k] = trial[k];
      }
    }
    correction(w_a, w_b, held, undo);
    for (int i = 0; i < 4; i++) v[i] -= undo[i];
  }
  integrate_and_clip(f, s, v, e);
}

// side_ccc.py _side_terms and _side_correction: each wheel against its side's mean; adds the
// correction to v, writes the weights and trial integrals
static void side_loops(const Firmware* f, double* s, const double* d, double* v,
                       double* weight, double* trial) {
  int h = f->n / 2;
  const double* cmd = s + f->at.command;
  double *eps = s + f->at.eps, *eps_integral = s + f->at.eps_integral;
  const Gains* g = &f->pair;
  for (int side = 0; side < 2; side++) {
    const double *c = cmd + side * h, *dd = d + side * h;
    double w_bar = np_mean(c, h), dd_mean = np_mean(dd, h), cmax = fabs(c[0]);
    for (int j = 1; j < h; j++) cmax = fabs(c[j]) > cmax ? fabs(c[j]) : cmax;
    double n_s = fabs(w_bar) > cmax ? fabs(w_bar) : cmax;
    n_s = n_s > f->omega_min ? n_s : f->omega_min;
    for (int j = 0; j < h; j++) {
      int i = side * h + j;
      double d_eps = (w_bar * dd[j] - c[j] * dd_mean) / n_s;
      weight[i] = w_bar / n_s;
      eps[i] = eps[i] + d_eps;
      trial[i] = eps_integral[i] + eps[i] * f->dt;
      double out = 2.0 * (g->kp * eps[i] + g->kd * d_eps / f->dt + g->ki * trial[i]);
      v[i] = -weight[i] * out;  // v holds the side terms here; the caller adds the rest
    }
  }
}

// side_ccc.py _left_right: the weights per wheel (-w_a left, +w_b right), C and its trial
static double left_right(const Firmware* f, double* s, const double* d, double* lr,
                         double* trial) {
  int h = f->n / 2;
  const double* cmd = s + f->at.command;
  double* eps = s + f->at.eps + f->n;  // the left/right loop's eps, then its integral
  double a = np_mean(cmd, h), b = np_mean(cmd + h, h);
  double norm = max3(fabs(a), fabs(b), f->omega_min), w_a = b / norm, w_b = a / norm;
  double d_eps = w_a * np_mean(d, h) - w_b * np_mean(d + h, h);
  eps[0] = eps[0] + d_eps;
  *trial = s[f->at.eps_integral + f->n] + eps[0] * f->dt;
  for (int i = 0; i < f->n; i++) lr[i] = i < h ? -w_a : w_b;
  return f->side.kp * eps[0] + f->side.kd * d_eps / f->dt + f->side.ki * *trial;
}

// side_ccc.py SideCoupledController.__call__'s anti-windup, then pid.py's clip
static void side_anti_windup(const Firmware* f, double* s, double* v, const double* e,
                             const double* weight, const double* trial_s, const double* lr,
                             double trial_lr) {
  int h = f->n / 2, clipped[2] = {0, 0};
  double *eps_integral = s + f->at.eps_integral, *integral = s + f->at.integral;
  for (int i = 0; i < f->n; i++) clipped[i / h] |= fabs(v[i]) > 1.0;
  for (int i = 0; i < f->n; i++) {
    int hold = clipped[i / h];
    v[i] += weight[i] * 2.0 * f->pair.ki * (trial_s[i] - eps_integral[i]) * (hold ? 1.0 : 0.0);
    if (!hold) eps_integral[i] = trial_s[i];
  }
  if (clipped[0] || clipped[1]) {
    for (int i = 0; i < f->n; i++) {
      v[i] -= lr[i] * f->side.ki * (trial_lr - eps_integral[f->n]);
    }
  } else {
    eps_integral[f->n] = trial_lr;
  }
  double* duty = s + f->at.duty;
  for (int i = 0; i < f->n; i++) {  // pid.py _clip_with_anti_windup
    double trial = integral[i] + e[i] * f->dt;
    int hold = fabs(v[i]) > 1.0 && v[i] * e[i] > 0.0;
    v[i] -= f->wheel.ki * (trial - integral[i]) * (hold ? 1.0 : 0.0);
    if (!hold) integral[i] = trial;
    duty[i] = clip1(v[i]);
  }
}

// side_ccc.py SideCoupledController.__call__
static void side_cycle(const Firmware* f, double* s) {
  double v[FW_MAX_WHEELS], e[FW_MAX_WHEELS], d[FW_MAX_WHEELS], side[FW_MAX_WHEELS];
  double weight[FW_MAX_WHEELS], trial_s[FW_MAX_WHEELS], lr[FW_MAX_WHEELS], trial_lr;
  double* integral = s + f->at.integral;
  wheel_terms(f, s, v, e, d);
  side_loops(f, s, d, side, weight, trial_s);
  double c_lr = left_right(f, s, d, lr, &trial_lr);
  int within = 1;
  for (int i = 0; i < f->n; i++) {
    double trial_w = integral[i] + e[i] * f->dt;
    v[i] += f->wheel.ki * trial_w + side[i] + lr[i] * c_lr;
    within &= fabs(v[i]) <= 1.0;
  }
  if (!within) {
    side_anti_windup(f, s, v, e, weight, trial_s, lr, trial_lr);
    return;
  }
  for (int i = 0; i < f->n; i++) {
    integral[i] = integral[i] + e[i] * f->dt;
    s[f->at.eps_integral + i] = trial_s[i];
    s[f->at.duty + i] = v[i];
  }
  s[f->at.eps_integral + f->n] = trial_lr;
}

// pid.py PIDController: the scalar path
static void pid_cycle(const Firmware* f, double* s) {
  double v[FW_MAX_WHEELS], e[FW_MAX_WHEELS], d[FW_MAX_WHEELS];
  wheel_terms(f, s, v, e, d);
  integrate_and_clip(f, s, v, e);
}

void p2os_cycle(const Firmware* f, double* s);  // p2os.c

void fw_cycle(const Firmware* f, double* s) {
  if (f->law == LAW_PID) {
    pid_cycle(f, s);
  } else if (f->law == LAW_CCC) {
    if (f->n == 4) {
      ccc4_cycle(f, s);
    } else {
      side_cycle(f, s);
    }
  } else {
    p2os_cycle(f, s);
  }
  s[ST_STARTED] = 1.0;
  s[ST_CYCLE] += 1.0;
}
