/*! @file main.cpp
 *  @brief The robot program with ArrlBridge_Controller: `arrl_bridge_ctrl m s` (simulator) or `m r` (robot).
 */

#include <main_helper.h>

#include "ArrlBridge_Controller.hpp"

int main(int argc, char** argv) {
  main_helper(argc, argv, new ArrlBridge_Controller());
  return 0;
}
