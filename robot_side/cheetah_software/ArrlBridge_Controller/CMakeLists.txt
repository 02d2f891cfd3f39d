# ArrlBridge_Controller as one more target of Cheetah-Software's build: this folder placed under its
# user/ (a copy or a link) and `add_subdirectory(ArrlBridge_Controller)` added to user/CMakeLists.txt
# (docs/deployment.md). Paths from Cheetah-Software's root, so a linked folder finds them too.
include_directories(${PROJECT_SOURCE_DIR})
include_directories(${PROJECT_SOURCE_DIR}/robot/include)
include_directories(${PROJECT_SOURCE_DIR}/common/include)
include_directories(${PROJECT_SOURCE_DIR}/lcm-types/cpp)
include_directories(${CMAKE_BINARY_DIR})  # Configuration.h
find_path(ARRL_EIGEN3_INCLUDE Eigen/Dense PATH_SUFFIXES eigen3)  # /usr/include/eigen3 on Debian and Ubuntu
include_directories(${ARRL_EIGEN3_INCLUDE})

add_executable(arrl_bridge_ctrl main.cpp ArrlBridge_Controller.cpp)
target_link_libraries(arrl_bridge_ctrl robot biomimetics dynacore_param_handler lcm)
