// rover_sim.firmware's operator: rover_sim/driver.py's operator and rover_sim.runner's loop
// around it, in C (operator.h says what and why). Each function names the Python it follows;
// the arithmetic is that Python's, operation for operation, in its order (built without fused
// multiply-adds or library built-ins, so every sqrt, cos and atan2 is the C library's, as
// Python's math calls it).

#include <math.h>
#include <string.h>

#include <mujoco/mujoco.h>

#include "operator.h"

#define OP_PI 3.141592653589793        // math.pi
#define OP_TWO_PI (2.0 * 3.141592653589793)  // 2.0 * math.pi
#define OP_MAX_WHEELS 8                     // firmware.h's FW_MAX_WHEELS

// Python's float %: the remainder with the divisor's sign (CPython's float_rem)
static double py_mod(double x, double y) {
  double mod = fmod(x, y);
  if (mod != 0.0) {
    if ((y < 0.0) != (mod < 0.0)) mod += y;
  } else {
    mod = copysign(0.0, y);
  }
  return mod;
}

// Python's min(a, b) and max(a, b): the first argument unless the second is beyond it
static double py_min(double a, double b) { return b < a ? b : a; }
static double py_max(double a, double b) { return b > a ? b : a; }

//---------------------------------- the path (rover_sim.paths.Path) -----------------------------

// Path._project: arc length of (px, py) on the segment ahead of or behind vertex i
static double project(const Operator* op, double px, double py, int i) {
  const double *xs = op->xs, *ys = op->ys, *s = op->s;
  if (i < op->npoints - 1) {
    double ex = xs[i + 1] - xs[i], ey = ys[i + 1] - ys[i];
    double t = ((px - xs[i]) * ex + (py - ys[i]) * ey) / (ex * ex + ey * ey);
    if (t > 0.0) return s[i] + py_min(t, 1.0) * (s[i + 1] - s[i]);
  }
  if (i > 0) {
    double ex = xs[i] - xs[i - 1], ey = ys[i] - ys[i - 1];
    double t = ((px - xs[i - 1]) * ex + (py - ys[i - 1]) * ey) / (ex * ex + ey * ey);
    if (t < 1.0) return s[i - 1] + py_max(t, 0.0) * (s[i] - s[i - 1]);
  }
  return s[i];
}

static double dist2_to(const Operator* op, int i, double px, double py) {
  double ex = op->xs[i] - px, ey = op->ys[i] - py;
  return ex * ex + ey * ey;
}

// Path.closest_arc_length without a hint: the first vertex nearest (px, py)
static int closest_vertex(const Operator* op, double px, double py) {
  int best = 0;
  double d = dist2_to(op, 0, px, py);
  for (int i = 1; i < op->npoints; i++) {
    double di = dist2_to(op, i, px, py);
    if (di < d) best = i, d = di;
  }
  return best;
}

// Path.closest_from: the hill-climb from vertex hint
static int climb(const Operator* op, double px, double py, int hint) {
  int last = op->npoints - 1;
  int i = hint < 0 ? 0 : hint > last ? last : hint, start = i;
  double d = dist2_to(op, i, px, py);
  while (i < last) {
    double dn = dist2_to(op, i + 1, px, py);
    if (dn >= d) break;
    i++, d = dn;
  }
  if (i == start) {
    while (i > 0) {
      double dn = dist2_to(op, i - 1, px, py);
      if (dn >= d) break;
      i--, d = dn;
    }
  }
  return i;
}

// Path.point_at_float: the point at arc length s, linear between vertices, clipped
static void point_at(const Operator* op, double s, double* x, double* y) {
  int lo = 0, hi = op->npoints;  // bisect_right(sl, s): the first index whose value is > s
  while (lo < hi) {
    int mid = (lo + hi) / 2;
    if (s < op->s[mid]) hi = mid;
    else lo = mid + 1;
  }
  int j = lo - 1;
  double f;
  if (j < 0) {
    j = 0, f = 0.0;
  } else if (j >= op->npoints - 1) {
    j = op->npoints - 2, f = 1.0;
  } else {
    f = (s - op->s[j]) / (op->s[j + 1] - op->s[j]);
  }
  *x = op->xs[j] + f * (op->xs[j + 1] - op->xs[j]);
  *y = op->ys[j] + f * (op->ys[j + 1] - op->ys[j]);
}

//---------------------------------- the follower (rover_sim.driver.Driver) ----------------------

// Driver._lookahead, and Joystick._lookahead's preview
static double lookahead(const Operator* op, double v) {
  double l = op->lookahead_base + op->lookahead_time * v;
  if (l < op->lookahead_min) l = op->lookahead_min;
  else if (l > op->lookahead_max) l = op->lookahead_max;
  if (op->joystick) {
    double preview = op->preview_time * v;
    return preview > l ? preview : l;
  }
  return l;
}

// Driver._settle: 1 once done
static int settle(Operator* op, double x, double y, double yaw, double t, double d) {
  if (d < 0.0) op->overshot = 1;
  double dt = t - op->t_prev, px = op->prev_x, py = op->prev_y, pyaw = op->prev_yaw;
  op->prev_x = x, op->prev_y = y, op->prev_yaw = yaw, op->t_prev = t;
  if (dt > 0.0) {
    double dyaw = py_mod(yaw - pyaw + OP_PI, OP_TWO_PI) - OP_PI;
    double dx = x - px, dy = y - py;
    int moving = sqrt(dx * dx + dy * dy) > op->still_speed * dt ||
                 fabs(dyaw) > op->still_yaw_rate * dt;
    if (moving) op->still_since = t;
  }
  if (t - op->still_since >= op->settle_time) {
    op->state = OP_DONE, op->settled = 1;
    return 1;
  }
  if (t - op->stop_time >= op->settle_timeout) {
    op->state = OP_DONE;
    return 1;
  }
  return 0;
}

// Driver._stop: latch the command to zero and start settling
static void stop(Operator* op, double x, double y, double yaw, double t, double d) {
  op->overshot = d < 0.0;
  op->state = OP_SETTLING;
  op->still_since = op->stop_time = t;
  op->prev_x = x, op->prev_y = y, op->prev_yaw = yaw, op->t_prev = t;
  op->v_prev = 0.0;
}

// Driver._drive: the speed law, then pure pursuit; the yaw rate into *omega, v returned
static double drive(Operator* op, double x, double y, double yaw, double t, double s, double d,
                    double* omega) {
  double v = op->speed, v_brake = sqrt(op->two_brake * d);
  if (v_brake < v) v = v_brake;
  double v_approach = op->approach_gain * d;
  if (v_approach < v) v = v_approach;
  if (v < op->creep) v = op->creep;
  double v_ramp = op->v_prev + op->accel * (t - op->t_prev);
  if (v_ramp < v) v = v_ramp;
  double s_goal = s + lookahead(op, v), gx, gy;
  if (s_goal <= op->length) {
    point_at(op, s_goal, &gx, &gy);
  } else {
    double extra = s_goal - op->length;
    gx = op->end_x + extra * op->end_dx;
    gy = op->end_y + extra * op->end_dy;
  }
  double dx = gx - x, dy = gy - y, cy = cos(yaw), sy = sin(yaw);
  double lateral = -sy * dx + cy * dy, dist2 = dx * dx + dy * dy;
  op->aim_lateral = lateral, op->aim_dist2 = dist2;
  op->v_prev = v, op->t_prev = t;
  *omega = dist2 > 1e-12 ? 2.0 * lateral / dist2 * v : 0.0;
  return v;
}

// Driver.command: (v, omega) into out; 1 once the run has ended
static int follow(Operator* op, double x, double y, double yaw, double t, double* out) {
  out[0] = out[1] = 0.0;
  if (!op->started) {
    op->started = 1, op->t0 = op->t_prev = t;
    op->prev_x = x, op->prev_y = y, op->prev_yaw = yaw;
  }
  int state = op->state;
  if (state != OP_DRIVING && state != OP_SETTLING) return 1;
  if (t - op->t0 > op->timeout) {
    op->state = OP_TIMED_OUT;
    return 1;
  }
  int i = op->hint < 0 ? closest_vertex(op, x, y) : climb(op, x, y, op->hint);
  double s = project(op, x, y, i), d;
  op->hint = i;
  double ex = op->xs[i] - x, ey = op->ys[i] - y;
  if (ex * ex + ey * ey > op->max_err2) {
    op->state = OP_LOST;
    return 1;
  }
  if (s >= op->zone_start) {
    d = (op->end_x - x) * op->end_dx + (op->end_y - y) * op->end_dy;
  } else {
    d = op->length - s;
  }
  if (state == OP_SETTLING) return settle(op, x, y, yaw, t, d);
  if (d <= op->stop_tolerance) {
    stop(op, x, y, yaw, t, d);
    return 0;
  }
  out[0] = drive(op, x, y, yaw, t, s, d, &out[1]);
  return 0;
}

//---------------------------------- the joystick (rover_sim.driver.Joystick) --------------------

// Joystick._throttle
static double throttle(const Operator* op, double v_d) {
  if (v_d <= 0.0) return 0.0;
  double step = op->speed / op->speed_steps, level = floor(v_d / step + 0.5);
  if ((double)op->speed_steps < level) level = op->speed_steps;
  level = level * step;
  return level >= op->creep ? level : op->creep;
}

// Joystick._sees_error
static int sees_error(const Operator* op, double v_d) {
  if (throttle(op, v_d) != op->stick_v) return 1;
  if (v_d <= 0.0 || op->state != OP_DRIVING) return 0;
  double held = op->stick_omega * op->aim_dist2 / (2.0 * v_d);
  return fabs(op->aim_lateral - held) > op->dead_band;
}

// Joystick.command: the sticks as held; 1 once the run has ended
static int joystick(Operator* op, double x, double y, double yaw, double t, double* out) {
  double want[2];
  if (follow(op, x, y, yaw, t, want)) {
    op->stick_v = op->stick_omega = out[0] = out[1] = 0.0;
    return 1;
  }
  if (op->pending && t >= op->pending_move - 1e-9) {
    op->stick_v = op->pending_v, op->stick_omega = op->pending_omega;
    if (op->ncorrections < op->corrections_cap) {
      double* row = op->corrections + 4 * op->ncorrections;
      row[0] = op->pending_seen, row[1] = op->pending_move;
      row[2] = op->pending_v, row[3] = op->pending_omega;
    }
    op->ncorrections++;
    op->pending = 0;
  }
  if (!op->pending && sees_error(op, want[0])) {
    double normal = op->normals_used < op->nnormals ? op->normals[op->normals_used] : 0.0;
    op->normals_used++;
    double reaction = op->reaction_time + op->reaction_sd * normal;
    reaction = py_min(py_max(reaction, op->reaction_low), op->reaction_high);
    op->pending = 1, op->pending_seen = t, op->pending_move = t + reaction;
    op->pending_v = throttle(op, want[0]);
    op->pending_omega = floor(want[1] / op->steer_step + 0.5) * op->steer_step;
  }
  out[0] = op->stick_v, out[1] = op->stick_omega;
  return 0;
}

//---------------------------------- the loop (rover_sim.runner) ---------------------------------

// Physics.pose then StartFrame.relative: the pose in the start frame into p (x, y, yaw)
static void relative_pose(Operator* op, const mjData* d, double* p) {
  const double* q = d->sensordata + op->quat_adr;
  double w = q[0], qx = q[1], qy = q[2], qz = q[3];
  double yaw = atan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz));
  op->yaw_unwrapped += py_mod(yaw - op->yaw_last + OP_PI, OP_TWO_PI) - OP_PI;
  op->yaw_last = yaw;
  double dx = d->sensordata[op->pos_adr] - op->x0, dy = d->sensordata[op->pos_adr + 1] - op->y0;
  p[0] = op->cos0 * dx + op->sin0 * dy;
  p[1] = -op->sin0 * dx + op->cos0 * dy;
  p[2] = op->yaw_unwrapped - op->yaw0;
}

// controllers.AckermannKinematics: each wheel steered along its contact point's velocity
// (atan2, folded into [-pi/2, pi/2] once any angle lies outside) and turned at its speed
// along that heading; the angles into the steering servos' ctrl
static void ackermann(Operator* op, double v, double omega, double* rates) {
  double vx[OP_MAX_WHEELS], vy[OP_MAX_WHEELS], delta[OP_MAX_WHEELS];
  int n = op->n, fold = 0;
  for (int j = 0; j < n; j++) {
    vx[j] = v - omega * op->wheel_y[j];
    vy[j] = omega * op->wheel_x[j];
    delta[j] = atan2(vy[j], vx[j]);
  }
  for (int j = 0; j < n && !fold; j++) {
    fold = !(-OP_PI / 2 <= delta[j] && delta[j] <= OP_PI / 2);  // NaN folds too
  }
  if (fold) {
    for (int j = 0; j < n; j++) if (delta[j] > OP_PI / 2) delta[j] -= OP_PI;
    for (int j = 0; j < n; j++) if (delta[j] < -OP_PI / 2) delta[j] += OP_PI;
  }
  for (int j = 0; j < n; j++) {
    rates[j] = (vx[j] * cos(delta[j]) + vy[j] * sin(delta[j])) / op->wheel_radius;
    op->steer[j] = delta[j];
  }
}

// _Loop.decide at control period k: the decision's wheel rates (skid steering,
// controllers.side_rates_from_twist; or ackermann) into its operator_cmd row and the
// firmware's command
static int decide(Operator* op, const mjData* d, int k) {
  double p[3], twist[2];
  relative_pose(op, d, p);
  double t = k * op->dt;
  int done = op->joystick ? joystick(op, p[0], p[1], p[2], t, twist)
                          : follow(op, p[0], p[1], p[2], t, twist);
  double v = twist[0], omega = twist[1];
  int row = k / op->operator_every;
  double* rates = op->operator_cmd + (size_t)(row < op->operator_rows ? row : 0) * op->n;
  if (op->ackermann) {
    ackermann(op, v, omega, rates);
  } else {
    double left = (v - omega * op->track / 2.0) / op->wheel_radius;
    double right = (v + omega * op->track / 2.0) / op->wheel_radius;
    for (int j = 0; j < op->n; j++) rates[j] = j < op->per_side ? left : right;
  }
  memcpy(op->command, rates, sizeof(double) * op->n);
  return done;
}

// run_loop_compiled's loop from control period k: decide, step to the next decision (one
// period once done), until done, the bound, or a divergence check's period is passed. Returns
// the period reached; *done set.
int rover_operator_drive(const mjModel* m, mjData* d, Operator* op, int k, int* done) {
  while (!*done && k < op->max_control) {
    int before = k;
    *done = decide(op, d, k);
    int periods = *done ? 1 : op->max_control - k < op->operator_every ? op->max_control - k
                                                                        : op->operator_every;
    for (int i = 0; i < periods * op->nstep; i++) mj_step(m, d);
    k += periods;
    if (k / op->check_every > before / op->check_every) break;
  }
  return k;
}

// one decision at period k without stepping (tests/test_compiled_operator.py); 1 once done
int rover_operator_decide(const mjData* d, Operator* op, int k) { return decide(op, d, k); }

// Python's x % y (tests/test_compiled_operator.py)
double rover_operator_py_mod(double x, double y) { return py_mod(x, y); }

// sizeof(Operator), for the host's twin of the struct
int rover_operator_size(void) { return (int)sizeof(Operator); }
