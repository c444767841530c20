// rover_sim.firmware's operator: the closed loop of rover_sim.runner for a skid-steered run in
// C, so that the host makes one call a simulated second instead of one per operator decision.
//
// operator.c holds rover_sim/driver.py's operator (the path follower, and the joystick model)
// and rover_sim.runner's loop around it, in their arithmetic: every decision reads the pose as
// rover_sim.physics.Physics.pose does, takes it into the start frame
// (rover_sim.episode.StartFrame.relative), decides as Driver.command (Joystick.command) does,
// turns the twist into wheel rates (skid steering: controllers.side_rates_from_twist;
// Ackermann: controllers.AckermannKinematics, its steering angles into the servos' ctrl),
// writes them into the firmware's command and the host's operator_cmd row, and steps MuJoCo to
// the next decision. tests/test_compiled_operator.py holds it to the Python, decision for decision, bit
// for bit; rover_sim/firmware/operator.py is the host's side (and the twin of this struct).
#ifndef ROVER_SIM_OPERATOR_H_
#define ROVER_SIM_OPERATOR_H_

// Driver states, in rover_sim.driver.DriverState's order.
enum { OP_DRIVING = 0, OP_SETTLING, OP_DONE, OP_TIMED_OUT, OP_LOST };

typedef struct {
  // the path (rover_sim.paths.Path): npoints vertices and their arc lengths, the host's arrays
  const double *xs, *ys, *s;
  int npoints;
  // the pose's sensordata addresses: the chassis quaternion (w x y z) and position
  int quat_adr, pos_adr;
  // the start frame (StartFrame: x, y, yaw and its cos and sin); Physics.pose's unwrapping
  double x0, y0, yaw0, cos0, sin0, yaw_unwrapped, yaw_last;
  // the follower's constants (Driver.__init__)
  double speed, timeout, stop_tolerance, two_brake, approach_gain, creep, accel;
  double lookahead_base, lookahead_time, lookahead_min, lookahead_max;
  double length, zone_start, max_err2, end_x, end_y, end_dx, end_dy;
  double still_speed, still_yaw_rate, settle_time, settle_timeout;
  // the joystick model (joystick 1; Joystick.__init__), its reaction-time normals drawn by
  // the host from the run's operator stream, in order, and the record of its corrections
  int joystick, speed_steps;
  double preview_time, dead_band, steer_step, reaction_time, reaction_sd, reaction_low,
      reaction_high;
  const double* normals;
  int nnormals, normals_used;
  double* corrections;  // (corrections_cap, 4): seen, moved, v, omega
  int corrections_cap, ncorrections;
  // the follower's state (Driver's attributes; hint < 0: none yet)
  int state, started, hint, overshot, settled, pending;
  double t0, t_prev, v_prev, prev_x, prev_y, prev_yaw, still_since, stop_time, aim_lateral,
      aim_dist2;
  double stick_v, stick_omega, pending_seen, pending_move, pending_v, pending_omega;
  // the loop (rover_sim.runner._Loop): the control period, s; control periods per decision;
  // physics steps per control period; the divergence check's and the bound's periods
  double dt;
  int operator_every, nstep, check_every, max_control;
  // skid steering: wheel radius and firmware track, m; n wheels, per_side a side (left first)
  double wheel_radius, track;
  int n, per_side;
  double* command;       // the firmware's command slots (n,), in plugin_state
  double* operator_cmd;  // the host's (rows, n): one row a decision
  int operator_rows;
  // Ackermann steering (ackermann 1): the wheels' contact points in the body frame (n,) each,
  // m, and the steering servos' ctrl slots (n,), written with the rates
  int ackermann;
  const double *wheel_x, *wheel_y;
  double* steer;
} Operator;

#endif  // ROVER_SIM_OPERATOR_H_
