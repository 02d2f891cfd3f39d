/*! @file BridgeSafety.hpp
 *  @brief The robot-side safety of the arrl LCM bridge: a state machine over plain arrays.
 *
 * Independent of Cheetah-Software and of LCM, so it is compiled and tested on its own
 * (tests/test_robot_side.py). ArrlBridge_Controller feeds it one tick at a time.
 *
 *   STAND   the controller's own PD brings the joints from where they are to the stance the
 *           export expects (smooth interpolation over stand_seconds), then holds them there;
 *   READY   joints within stance_tolerance of the stance and pitch within
 *           stance_pitch_tolerance of stance_pitch: the first command received hands over;
 *   BRIDGE  each accepted command is written to the leg controller every tick until the next;
 *   DAMP    latched: kp 0, tau_ff 0, kd damping_kd, until the program restarts. Entered when
 *           the last command is older than command_timeout, |pitch - pitch at hand-over| passes
 *           pitch_limit, or a command is not finite or outside the joint, gain or torque limits.
 *
 * Commands that arrive before READY are counted and dropped: nothing reaches the joints from
 * the outside until the robot stands as the export expects.
 */

#ifndef ARRL_BRIDGE_SAFETY_HPP
#define ARRL_BRIDGE_SAFETY_HPP

#include <array>
#include <cmath>
#include <cstdio>
#include <string>

namespace arrl {

constexpr int kJoints = 12;  // (FR, FL, RR, RL) x (abad, hip, knee), Cheetah-Software's order
using Joints = std::array<double, kJoints>;

/*! Limits and stance from the export (written by `arrl robot-params`). */
struct BridgeLimits {
  Joints q_min{}, q_max{};  // rad, the export's joint ranges
  Joints tau_max{};         // N m, the export's torque limits
  double max_kp = 200.0;    // N m/rad
  double max_kd = 10.0;     // N m s/rad
  double damping_kd = 1.0;  // N m s/rad of the damping command
  double command_timeout = 0.1;  // s without a command: damping
  double pitch_limit = 0.65;     // rad of |pitch - pitch at hand-over|: damping
  Joints stance_q{};             // rad, the stance the export starts from
  double stance_tolerance = 0.15;       // rad, per joint, to count as standing in it
  double stance_pitch = 0.0;            // rad, nose-up positive (the project's Y-Z-X pitch)
  double stance_pitch_tolerance = 0.2;  // rad
  double stand_kp = 80.0, stand_kd = 2.0;  // the robot-side PD of STAND and READY
  double stand_seconds = 3.0;              // s of the interpolation to the stance
};

/*! One leg-controller command in joint space. */
struct JointCommand {
  Joints q_des{}, qd_des{}, tau_ff{}, kp{}, kd{};
};

enum class Mode { STAND, READY, BRIDGE, DAMP };

inline const char* modeName(Mode mode) {
  switch (mode) {
    case Mode::STAND: return "STAND";
    case Mode::READY: return "READY";
    case Mode::BRIDGE: return "BRIDGE";
    default: return "DAMP";
  }
}

/*! Why a command cannot be carried out ("" when it can). */
inline std::string commandFault(const JointCommand& c, const BridgeLimits& l) {
  char text[160];
  for (int i = 0; i < kJoints; i++) {
    const double values[5] = {c.q_des[i], c.qd_des[i], c.tau_ff[i], c.kp[i], c.kd[i]};
    for (double v : values)
      if (!std::isfinite(v)) return "non-finite command";
    if (c.q_des[i] < l.q_min[i] || c.q_des[i] > l.q_max[i]) {
      std::snprintf(text, sizeof(text), "q_des[%d] %.3f rad outside [%.3f, %.3f]", i, c.q_des[i], l.q_min[i],
                    l.q_max[i]);
      return text;
    }
    if (c.kp[i] < 0 || c.kp[i] > l.max_kp || c.kd[i] < 0 || c.kd[i] > l.max_kd) {
      std::snprintf(text, sizeof(text), "gains[%d] kp %.1f kd %.2f outside [0, %.1f] x [0, %.2f]", i, c.kp[i],
                    c.kd[i], l.max_kp, l.max_kd);
      return text;
    }
    if (std::fabs(c.tau_ff[i]) > l.tau_max[i]) {
      std::snprintf(text, sizeof(text), "tau_ff[%d] %.2f N m past %.2f", i, c.tau_ff[i], l.tau_max[i]);
      return text;
    }
  }
  return "";
}

/*! The state machine; one call of tick() per leg-controller tick (500 Hz). */
class BridgeSafety {
 public:
  explicit BridgeSafety(const BridgeLimits& limits) : _limits(limits) {}

  /*! A command from the bus, received at `now` (s, monotonic). */
  void receive(const JointCommand& command, double now) {
    if (_mode == Mode::DAMP) return;
    if (_mode == Mode::STAND) {
      _dropped++;
      return;
    }
    std::string fault = commandFault(command, _limits);
    if (!fault.empty()) {
      latch("out-of-limit command: " + fault, now);
      return;
    }
    if (_mode == Mode::READY) {
      _mode = Mode::BRIDGE;
      _pitch_ref = _pitch;
      log(now, "READY -> BRIDGE: hand-over (pitch_ref " + std::to_string(_pitch_ref) + " rad)");
    }
    _command = command;
    _last_command = now;
    _accepted++;
  }

  /*! This tick's command for the measured joints `q` and pitch at time `now`. */
  JointCommand tick(const Joints& q, double pitch, double now) {
    _pitch = pitch;
    if (!_started) {
      _started = true;
      _t0 = now;
      _q0 = q;
      log(now, std::string("start in ") + modeName(_mode));
    }
    switch (_mode) {
      case Mode::STAND:
      case Mode::READY: {
        double s = _limits.stand_seconds > 0 ? std::fmin(1.0, (now - _t0) / _limits.stand_seconds) : 1.0;
        if (_mode == Mode::STAND && s >= 1.0 && inStance(q, pitch)) {
          _mode = Mode::READY;
          log(now, "STAND -> READY: in the expected stance");
        }
        return standCommand(s);
      }
      case Mode::BRIDGE:
        if (now - _last_command > _limits.command_timeout) {
          latch("no command for " + std::to_string(int(1000 * (now - _last_command))) + " ms", now);
        } else if (std::fabs(pitch - _pitch_ref) > _limits.pitch_limit) {
          latch("|pitch - pitch_ref| " + std::to_string(std::fabs(pitch - _pitch_ref)) + " rad past limit", now);
        } else {
          return _command;
        }
        return damping(q);
      default:
        return damping(q);
    }
  }

  bool inStance(const Joints& q, double pitch) const {
    for (int i = 0; i < kJoints; i++)
      if (!(std::fabs(q[i] - _limits.stance_q[i]) <= _limits.stance_tolerance)) return false;
    return std::fabs(pitch - _limits.stance_pitch) <= _limits.stance_pitch_tolerance;
  }

  void latch(const std::string& reason, double now) {
    if (_mode == Mode::DAMP) return;
    log(now, std::string(modeName(_mode)) + " -> DAMP: " + reason + " (last command at " +
                 std::to_string(_last_command) + ")");
    _mode = Mode::DAMP;
    _reason = reason;
  }

  Mode mode() const { return _mode; }
  const std::string& reason() const { return _reason; }
  long accepted() const { return _accepted; }
  long dropped() const { return _dropped; }
  double lastCommandTime() const { return _last_command; }

 private:
  JointCommand standCommand(double s) const {
    JointCommand c;
    double w = s * s * (3 - 2 * s);  // smoothstep: no jump in target speed at either end
    for (int i = 0; i < kJoints; i++) {
      c.q_des[i] = (1 - w) * _q0[i] + w * _limits.stance_q[i];
      c.kp[i] = _limits.stand_kp;
      c.kd[i] = _limits.stand_kd;
    }
    return c;
  }

  JointCommand damping(const Joints& q) const {
    JointCommand c;
    for (int i = 0; i < kJoints; i++) {
      c.q_des[i] = std::isfinite(q[i]) ? std::fmin(std::fmax(q[i], _limits.q_min[i]), _limits.q_max[i]) : 0.0;
      c.kd[i] = _limits.damping_kd;
    }
    return c;
  }

  void log(double now, const std::string& text) const {
    std::printf("[arrl-bridge] t=%.4f %s\n", now, text.c_str());
    std::fflush(stdout);
  }

  BridgeLimits _limits;
  Mode _mode = Mode::STAND;
  JointCommand _command{};
  Joints _q0{};
  double _t0 = 0, _last_command = -1, _pitch = 0, _pitch_ref = 0;
  bool _started = false;
  long _accepted = 0, _dropped = 0;
  std::string _reason;
};

}  // namespace arrl

#endif  // ARRL_BRIDGE_SAFETY_HPP
