/*! @file ArrlBridge_Controller.hpp
 *  @brief A Cheetah-Software user controller that carries out the arrl LCM bridge's commands.
 *
 * The off-robot side (`arrl deploy EXPORT --target lcm`) publishes leg_control_command_lcmt on
 * the channel `arrl_leg_command` (ARRL_COMMAND_CHANNEL overrides it) at 50 Hz. This controller
 * drains that channel every 500 Hz tick and writes the last accepted command's joint targets,
 * gains and feed-forward torques to the leg controller; BridgeSafety decides when it may.
 * Cheetah-Software's RobotRunner goes on publishing its telemetry (leg_control_data,
 * state_estimator, leg_control_command), which the bridge reads.
 */

#ifndef ARRL_BRIDGE_CONTROLLER_HPP
#define ARRL_BRIDGE_CONTROLLER_HPP

#include <RobotController.h>
#include <lcm/lcm-cpp.hpp>

#include <cstdio>
#include <memory>
#include <string>

#include "ArrlBridgeUserParameters.h"
#include "BridgeSafety.hpp"
#include "leg_control_command_lcmt.hpp"

class ArrlBridge_Controller : public RobotController {
 public:
  ArrlBridge_Controller();
  ~ArrlBridge_Controller() override;

  void initializeController() override;
  void runController() override;
  void updateVisualization() override {}
  ControlParameters* getUserControlParameters() override { return &_parameters; }
  void Estop() override;

 private:
  void onCommand(const lcm::ReceiveBuffer* buffer, const std::string& channel, const leg_control_command_lcmt* msg);
  arrl::BridgeLimits limitsFromParameters() const;
  double pitch() const;

  ArrlBridgeUserParameters _parameters;
  lcm::LCM _lcm;
  std::string _channel;
  std::unique_ptr<arrl::BridgeSafety> _safety;
  FILE* _receipts = nullptr;  // ARRL_BRIDGE_LOG: one line per received command (monotonic s, q_des[0..2])
  long _ticks = 0;
};

#endif  // ARRL_BRIDGE_CONTROLLER_HPP
