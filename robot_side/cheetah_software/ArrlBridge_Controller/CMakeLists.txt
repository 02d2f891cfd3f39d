# ArrlBridge_Controller as one more target of Cheetah-Software's build: place this folder under its
# user/ and add `add_subdirectory(ArrlBridge_Controller)` to user/CMakeLists.txt (docs/deployment.md).
include_directories(${PROJECT_SOURCE_DIR})
include_directories("../../robot/include")
include_directories("../../common/include/")
include_directories("../../lcm-types/cpp")

add_executable(arrl_bridge_ctrl main.cpp ArrlBridge_Controller.cpp)
target_link_libraries(arrl_bridge_ctrl robot biomimetics dynacore_param_handler lcm)
