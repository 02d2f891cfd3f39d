#include "ArrlBridge_Controller.hpp"

#include <time.h>

#include <cmath>
#include <cstdlib>

namespace {

// The clock Python's time.monotonic() reads too: robot-side and bridge times compare directly.
double monotonic() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

const char* envOr(const char* name, const char* fallback) {
  const char* value = std::getenv(name);
  return value && *value ? value : fallback;
}

}  // namespace

ArrlBridge_Controller::ArrlBridge_Controller()
    : _lcm(envOr("ARRL_LCM_URL", "udpm://239.255.76.67:7667?ttl=255")),
      _channel(envOr("ARRL_COMMAND_CHANNEL", "arrl_leg_command")) {}

ArrlBridge_Controller::~ArrlBridge_Controller() {
  if (_receipts) std::fclose(_receipts);
}

arrl::BridgeLimits ArrlBridge_Controller::limitsFromParameters() const {
  const ArrlBridgeUserParameters& p = _parameters;
  arrl::BridgeLimits l;
  const Vec3<double>* q_min[4] = {&p.q_min_FR, &p.q_min_FL, &p.q_min_RR, &p.q_min_RL};
  const Vec3<double>* q_max[4] = {&p.q_max_FR, &p.q_max_FL, &p.q_max_RR, &p.q_max_RL};
  const Vec3<double>* tau_max[4] = {&p.tau_max_FR, &p.tau_max_FL, &p.tau_max_RR, &p.tau_max_RL};
  const Vec3<double>* stance[4] = {&p.stance_q_FR, &p.stance_q_FL, &p.stance_q_RR, &p.stance_q_RL};
  for (int leg = 0; leg < 4; leg++) {
    for (int j = 0; j < 3; j++) {
      l.q_min[3 * leg + j] = (*q_min[leg])[j];
      l.q_max[3 * leg + j] = (*q_max[leg])[j];
      l.tau_max[3 * leg + j] = (*tau_max[leg])[j];
      l.stance_q[3 * leg + j] = (*stance[leg])[j];
    }
  }
  l.max_kp = p.max_kp;
  l.max_kd = p.max_kd;
  l.damping_kd = p.damping_kd;
  l.command_timeout = p.command_timeout;
  l.pitch_limit = p.pitch_limit;
  l.stance_tolerance = p.stance_tolerance;
  l.stance_pitch = p.stance_pitch;
  l.stance_pitch_tolerance = p.stance_pitch_tolerance;
  l.stand_kp = p.stand_kp;
  l.stand_kd = p.stand_kd;
  l.stand_seconds = p.stand_seconds;
  return l;
}

void ArrlBridge_Controller::initializeController() {
  if (!_lcm.good()) throw std::runtime_error("ArrlBridge_Controller: LCM is not available");
  _safety.reset(new arrl::BridgeSafety(limitsFromParameters()));
  _lcm.subscribe(_channel, &ArrlBridge_Controller::onCommand, this);
  const char* log = std::getenv("ARRL_BRIDGE_LOG");
  if (log && *log) _receipts = std::fopen(log, "w");
  std::printf("[arrl-bridge] listening on %s\n", _channel.c_str());
}

void ArrlBridge_Controller::onCommand(const lcm::ReceiveBuffer*, const std::string&,
                                      const leg_control_command_lcmt* msg) {
  double now = monotonic();
  arrl::JointCommand c;
  for (int i = 0; i < arrl::kJoints; i++) {
    c.q_des[i] = msg->q_des[i];
    c.qd_des[i] = msg->qd_des[i];
    c.tau_ff[i] = msg->tau_ff[i];
    c.kp[i] = msg->kp_joint[i];
    c.kd[i] = msg->kd_joint[i];
  }
  if (_receipts) std::fprintf(_receipts, "%.6f %.6f %.6f %.6f\n", now, msg->q_des[0], msg->q_des[1], msg->q_des[2]);
  _safety->receive(c, now);
}

double ArrlBridge_Controller::pitch() const {
  // the project's Y-Z-X pitch, nose-up positive: atan2(R20, R00) of the body-to-world rotation
  const Quat<float>& q = _stateEstimate->orientation;  // (w, x, y, z)
  double w = q[0], x = q[1], y = q[2], z = q[3];
  return std::atan2(2 * (x * z - w * y), 1 - 2 * (y * y + z * z));
}

void ArrlBridge_Controller::runController() {
  while (_lcm.handleTimeout(0) > 0) {
  }  // everything received since the last tick, without waiting
  double now = monotonic();
  arrl::Joints q;
  for (int leg = 0; leg < 4; leg++)
    for (int j = 0; j < 3; j++) q[3 * leg + j] = _legController->datas[leg].q[j];
  arrl::JointCommand c = _safety->tick(q, pitch(), now);
  for (int leg = 0; leg < 4; leg++) {
    LegControllerCommand<float>& out = _legController->commands[leg];
    out.zero();
    for (int j = 0; j < 3; j++) {
      int i = 3 * leg + j;
      out.qDes[j] = c.q_des[i];
      out.qdDes[j] = c.qd_des[i];
      out.tauFeedForward[j] = c.tau_ff[i];
      out.kpJoint(j, j) = c.kp[i];
      out.kdJoint(j, j) = c.kd[i];
    }
  }
  _legController->_legsEnabled = true;
  if (++_ticks % 2500 == 0) {  // every 5 s at 500 Hz
    std::printf("[arrl-bridge] t=%.4f %s, %ld commands accepted, %ld dropped before hand-over\n", now,
                arrl::modeName(_safety->mode()), _safety->accepted(), _safety->dropped());
    std::fflush(stdout);
  }
  if (_receipts && _ticks % 500 == 0) std::fflush(_receipts);
}

void ArrlBridge_Controller::Estop() {
  if (_safety) _safety->latch("Cheetah-Software e-stop", monotonic());
}
