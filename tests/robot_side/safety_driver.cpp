// Drives arrl::BridgeSafety from lines on stdin, for tests/test_robot_side.py.
//   limits <12 q_min> <12 q_max> <12 tau_max> <12 stance_q> <11 scalars in BridgeLimits' order>
//   tick <t> <pitch> <12 q>                          -> prints "<MODE> <kp[0]> <kd[0]> <12 q_des>"
//   recv <t> <12 q_des> <12 qd_des> <12 tau_ff> <12 kp> <12 kd>  -> prints "<MODE>"
#include <cstdlib>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>

#include "BridgeSafety.hpp"

static double readNumber(std::istream& in) {  // strtod: "nan" and "inf" too, which operator>> refuses
  std::string token;
  in >> token;
  return std::strtod(token.c_str(), nullptr);
}

static void readJoints(std::istream& in, arrl::Joints& j) {
  for (double& v : j) v = readNumber(in);
}

int main() {
  std::unique_ptr<arrl::BridgeSafety> safety;
  std::string line;
  while (std::getline(std::cin, line)) {
    std::istringstream in(line);
    std::string op;
    in >> op;
    if (op == "limits") {
      arrl::BridgeLimits l;
      readJoints(in, l.q_min);
      readJoints(in, l.q_max);
      readJoints(in, l.tau_max);
      readJoints(in, l.stance_q);
      in >> l.command_timeout >> l.pitch_limit >> l.max_kp >> l.max_kd >> l.damping_kd >> l.stance_tolerance >>
          l.stance_pitch >> l.stance_pitch_tolerance >> l.stand_kp >> l.stand_kd >> l.stand_seconds;
      safety.reset(new arrl::BridgeSafety(l));
      std::cerr << "ok" << std::endl;
    } else if (op == "tick") {
      double t, pitch;
      arrl::Joints q;
      in >> t >> pitch;
      readJoints(in, q);
      arrl::JointCommand c = safety->tick(q, pitch, t);
      std::cerr << arrl::modeName(safety->mode()) << " " << c.kp[0] << " " << c.kd[0];
      for (double v : c.q_des) std::cerr << " " << v;
      std::cerr << std::endl;
    } else if (op == "recv") {
      double t;
      arrl::JointCommand c;
      in >> t;
      readJoints(in, c.q_des);
      readJoints(in, c.qd_des);
      readJoints(in, c.tau_ff);
      readJoints(in, c.kp);
      readJoints(in, c.kd);
      safety->receive(c, t);
      std::cerr << arrl::modeName(safety->mode()) << std::endl;
    }
  }
  return 0;
}
