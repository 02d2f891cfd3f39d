/*! @file ArrlBridgeUserParameters.h
 *  @brief The user parameters of ArrlBridge_Controller: an export's limits and stance.
 *
 * `arrl robot-params EXPORT_DIR --out FILE.yaml` writes them from the export's deploy.json
 * (joint and torque limits, pitch limit, stance); the simulator's panel or the robot program
 * loads the file (docs/deployment.md). Per-leg vectors are (abad, hip, knee).
 */

#ifndef ARRL_BRIDGE_USER_PARAMETERS_H
#define ARRL_BRIDGE_USER_PARAMETERS_H

#include "ControlParameters/ControlParameters.h"

#define ARRL_LEG_PARAMETERS(prefix) \
  INIT_PARAMETER(prefix##_FR), INIT_PARAMETER(prefix##_FL), INIT_PARAMETER(prefix##_RR), INIT_PARAMETER(prefix##_RL)

class ArrlBridgeUserParameters : public ControlParameters {
 public:
  ArrlBridgeUserParameters()
      : ControlParameters("user-parameters"),
        INIT_PARAMETER(command_timeout),
        INIT_PARAMETER(pitch_limit),
        INIT_PARAMETER(max_kp),
        INIT_PARAMETER(max_kd),
        INIT_PARAMETER(damping_kd),
        INIT_PARAMETER(stance_tolerance),
        INIT_PARAMETER(stance_pitch),
        INIT_PARAMETER(stance_pitch_tolerance),
        INIT_PARAMETER(stand_kp),
        INIT_PARAMETER(stand_kd),
        INIT_PARAMETER(stand_seconds),
        ARRL_LEG_PARAMETERS(q_min),
        ARRL_LEG_PARAMETERS(q_max),
        ARRL_LEG_PARAMETERS(tau_max),
        ARRL_LEG_PARAMETERS(stance_q) {}

  DECLARE_PARAMETER(double, command_timeout);  // s without a command: damping
  DECLARE_PARAMETER(double, pitch_limit);      // rad of |pitch - pitch at hand-over|: damping
  DECLARE_PARAMETER(double, max_kp);           // N m/rad
  DECLARE_PARAMETER(double, max_kd);           // N m s/rad
  DECLARE_PARAMETER(double, damping_kd);       // N m s/rad of the damping command
  DECLARE_PARAMETER(double, stance_tolerance);        // rad per joint
  DECLARE_PARAMETER(double, stance_pitch);            // rad, nose-up positive
  DECLARE_PARAMETER(double, stance_pitch_tolerance);  // rad
  DECLARE_PARAMETER(double, stand_kp);       // N m/rad of the robot-side stand
  DECLARE_PARAMETER(double, stand_kd);       // N m s/rad
  DECLARE_PARAMETER(double, stand_seconds);  // s of the interpolation to the stance
  DECLARE_PARAMETER(Vec3<double>, q_min_FR);
  DECLARE_PARAMETER(Vec3<double>, q_min_FL);
  DECLARE_PARAMETER(Vec3<double>, q_min_RR);
  DECLARE_PARAMETER(Vec3<double>, q_min_RL);
  DECLARE_PARAMETER(Vec3<double>, q_max_FR);
  DECLARE_PARAMETER(Vec3<double>, q_max_FL);
  DECLARE_PARAMETER(Vec3<double>, q_max_RR);
  DECLARE_PARAMETER(Vec3<double>, q_max_RL);
  DECLARE_PARAMETER(Vec3<double>, tau_max_FR);
  DECLARE_PARAMETER(Vec3<double>, tau_max_FL);
  DECLARE_PARAMETER(Vec3<double>, tau_max_RR);
  DECLARE_PARAMETER(Vec3<double>, tau_max_RL);
  DECLARE_PARAMETER(Vec3<double>, stance_q_FR);
  DECLARE_PARAMETER(Vec3<double>, stance_q_FL);
  DECLARE_PARAMETER(Vec3<double>, stance_q_RR);
  DECLARE_PARAMETER(Vec3<double>, stance_q_RL);
};

#endif  // ARRL_BRIDGE_USER_PARAMETERS_H
