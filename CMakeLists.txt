# densort — one build: libdensort, densort-engine (later), densort._core, C++ tests.
cmake_minimum_required(VERSION 3.20)
project(densort VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(DENSORT_BUILD_TESTS "Build the C++ tests (GoogleTest)" ON)
option(DENSORT_BUILD_PYTHON "Build the pybind11 module densort._core" ON)
option(DENSORT_BUILD_BENCH "Build the benchmarks" ON)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(orocos_kdl REQUIRED)
find_package(urdfdom REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(Threads REQUIRED)

# ---------------------------------------------------------------- libdensort
add_library(densort STATIC
  cpp/src/rigid_body.cpp
  cpp/src/joint_drive.cpp
  cpp/src/robot_model.cpp
  cpp/src/dynamics.cpp
  cpp/src/trajectory.cpp
  cpp/src/velocity_estimator.cpp
  cpp/src/controller.cpp
  cpp/src/plant.cpp
  cpp/src/drive.cpp
  cpp/src/scenario.cpp
  cpp/src/control_cycle.cpp
  cpp/src/simulation.cpp
  cpp/src/supervisor.cpp
  cpp/src/engine.cpp
  cpp/src/neural_model.cpp
  cpp/src/regressor.cpp
  cpp/src/excitation.cpp
  cpp/src/drives/bcap.cpp
  cpp/src/drives/stream_frame.cpp
  cpp/src/drives/link.cpp
  cpp/src/drives/stream_drive.cpp
  cpp/src/drives/bcap_drive.cpp
)
target_include_directories(densort PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/cpp/include ${orocos_kdl_INCLUDE_DIRS}
                                   PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/cpp/src)
target_link_libraries(densort PUBLIC Eigen3::Eigen ${orocos_kdl_LIBRARIES} Threads::Threads
                              PRIVATE urdfdom::urdfdom_model yaml-cpp)
target_compile_options(densort PRIVATE -Wall -Wextra -Wno-deprecated-copy)
# KDL's headers trip -Wdeprecated-copy on gcc 12; it is KDL's, not ours.

# ---------------------------------------------------------------- LCM
# LCM comes from the PyPI wheel `lcm` 1.5 (liblcm, its headers, lcmConfig.cmake
# and lcm-gen), installed in the build's Python environment. Debian's liblcm
# 1.3.1 has a wrapping bounds check in its fragment reassembly (a crafted UDP
# fragment is a remote heap write) and its lcm-logger drops messages above
# about 1 kHz (docs/engine.md). The engine links liblcm statically.
find_package(Python 3.9 REQUIRED COMPONENTS Interpreter)
execute_process(COMMAND ${Python_EXECUTABLE} -c "import lcm, os; print(os.path.dirname(os.path.dirname(lcm.__file__)))"
                OUTPUT_VARIABLE LCM_SITE OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE LCM_SITE_RC)
if(NOT LCM_SITE_RC EQUAL 0)
  message(FATAL_ERROR "the Python package 'lcm' (>= 1.5, PyPI) is needed for liblcm and lcm-gen: pip install 'lcm>=1.5'")
endif()
find_package(PkgConfig REQUIRED)
pkg_check_modules(GLIB REQUIRED IMPORTED_TARGET glib-2.0)
if(NOT TARGET GLib2::glib)
  add_library(GLib2::glib INTERFACE IMPORTED)
  target_link_libraries(GLib2::glib INTERFACE PkgConfig::GLIB)
endif()
find_package(lcm 1.5 CONFIG REQUIRED NO_DEFAULT_PATH PATHS ${LCM_SITE}/lib/lcm/cmake)
get_target_property(LCM_GEN lcm-gen IMPORTED_LOCATION_RELEASE)
message(STATUS "densort: LCM ${lcm_VERSION} from ${LCM_SITE} (lcm-gen ${LCM_GEN})")

# ---------------------------------------------------------------- LCM types
# Generated at build time from lcm_types/ (never committed, so never stale).
file(GLOB DENSORT_LCM_TYPES ${CMAKE_CURRENT_SOURCE_DIR}/lcm_types/densort/*.lcm)
set(LCM_CPP_DIR ${CMAKE_CURRENT_BINARY_DIR}/lcmgen/cpp)
set(LCM_PY_DIR ${CMAKE_CURRENT_BINARY_DIR}/lcmgen/py)
set(LCM_OUTPUTS)
foreach(f ${DENSORT_LCM_TYPES})
  get_filename_component(stem ${f} NAME_WE)
  list(APPEND LCM_OUTPUTS ${LCM_CPP_DIR}/densort/${stem}.hpp ${LCM_PY_DIR}/densort/${stem}.py)
endforeach()
add_custom_command(
  OUTPUT ${LCM_OUTPUTS}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${LCM_CPP_DIR} ${LCM_PY_DIR}
  COMMAND ${LCM_GEN} --cpp --cpp-hpath ${LCM_CPP_DIR} ${DENSORT_LCM_TYPES}
  COMMAND ${LCM_GEN} --python --ppath ${LCM_PY_DIR} ${DENSORT_LCM_TYPES}
  DEPENDS ${DENSORT_LCM_TYPES}
  COMMENT "lcm-gen: densort message types")
add_custom_target(densort_lcmtypes ALL DEPENDS ${LCM_OUTPUTS})

# ---------------------------------------------------------------- densort-engine
add_executable(densort-engine cpp/src/engine_main.cpp)
add_dependencies(densort-engine densort_lcmtypes)
target_include_directories(densort-engine PRIVATE ${LCM_CPP_DIR})
target_link_libraries(densort-engine PRIVATE densort lcm-static Threads::Threads)
target_compile_options(densort-engine PRIVATE -Wall -Wextra -Wno-deprecated-copy)
# ---------------------------------------------------------------- densort-rc7m-emu
add_executable(densort-rc7m-emu cpp/src/rc7m_emu_main.cpp)
target_link_libraries(densort-rc7m-emu PRIVATE densort Threads::Threads)
target_compile_options(densort-rc7m-emu PRIVATE -Wall -Wextra -Wno-deprecated-copy)
if(SKBUILD)
  install(TARGETS densort-engine densort-rc7m-emu RUNTIME DESTINATION ${SKBUILD_SCRIPTS_DIR})
  install(DIRECTORY ${LCM_PY_DIR}/densort/ DESTINATION densort/lcmtypes FILES_MATCHING PATTERN "*.py")
endif()

# ---------------------------------------------------------------- Python module
if(DENSORT_BUILD_PYTHON)
  find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
  find_package(pybind11 CONFIG REQUIRED)
  pybind11_add_module(_core MODULE
    cpp/bindings/module.cpp
    cpp/bindings/bind_model.cpp
    cpp/bindings/bind_control.cpp
    cpp/bindings/bind_ident.cpp
  )
  target_link_libraries(_core PRIVATE densort)
  target_include_directories(_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/cpp/bindings)
  if(SKBUILD)
    install(TARGETS _core LIBRARY DESTINATION densort)
  endif()
endif()

# ---------------------------------------------------------------- tests
if(DENSORT_BUILD_TESTS)
  find_package(GTest REQUIRED)
  find_library(KDL_PARSER_LIB kdl_parser REQUIRED)  # test-only reference
  enable_testing()
  add_executable(densort_tests
    tests/cpp/test_main.cpp
    tests/cpp/test_dynamics.cpp
    tests/cpp/test_control.cpp
    tests/cpp/test_neural.cpp
    tests/cpp/test_drives.cpp
    tests/cpp/test_ident.cpp
  )
  target_link_libraries(densort_tests PRIVATE densort GTest::gtest ${KDL_PARSER_LIB} urdfdom::urdfdom_model ${CMAKE_DL_LIBS})
  target_compile_definitions(densort_tests PRIVATE DENSORT_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/python/densort/data")
  target_compile_options(densort_tests PRIVATE -Wno-deprecated-copy)
  include(GoogleTest)
  gtest_discover_tests(densort_tests DISCOVERY_MODE PRE_TEST)
endif()

# ---------------------------------------------------------------- benchmarks
if(DENSORT_BUILD_BENCH)
  add_executable(densort_bench_dynamics bench/bench_dynamics.cpp)
  target_link_libraries(densort_bench_dynamics PRIVATE densort)
  target_compile_definitions(densort_bench_dynamics PRIVATE DENSORT_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/python/densort/data")
  target_compile_options(densort_bench_dynamics PRIVATE -Wno-deprecated-copy)
  add_executable(densort_bench_nn bench/bench_nn.cpp)
  target_link_libraries(densort_bench_nn PRIVATE densort)
  target_compile_definitions(densort_bench_nn PRIVATE DENSORT_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/python/densort/data")
  target_compile_options(densort_bench_nn PRIVATE -Wno-deprecated-copy)
  add_executable(densort_bench_sim bench/bench_sim.cpp)
  target_link_libraries(densort_bench_sim PRIVATE densort)
  target_compile_definitions(densort_bench_sim PRIVATE DENSORT_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/python/densort/data")
  target_compile_options(densort_bench_sim PRIVATE -Wno-deprecated-copy)
endif()
