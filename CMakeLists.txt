# densort — one build: libdensort (densort::core, densort::engine), densort-engine,
# densort-rc7m-emu, densort._core, and (development builds) the C++ tests and benchmarks.
cmake_minimum_required(VERSION 3.20)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(densortVersion)  # DENSORT_VERSION from pyproject.toml, the one source of the version
project(densort VERSION ${DENSORT_VERSION} LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
include(GNUInstallDirs)

# Off by default, so that `pip wheel .` and a plain `cmake` build need no GoogleTest;
# tools/setup's development install turns both on (tools/test runs them).
option(DENSORT_BUILD_TESTS "Build the C++ tests (GoogleTest)" OFF)
option(DENSORT_BUILD_PYTHON "Build the pybind11 module densort._core" ON)
option(DENSORT_BUILD_BENCH "Build the benchmarks" OFF)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(orocos_kdl REQUIRED)
find_package(urdfdom REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SODIUM REQUIRED IMPORTED_TARGET libsodium)  # HMAC-SHA-256, random ids (densort/auth.hpp)

# ---------------------------------------------------------------- libdensort
# Two static libraries, installed as the CMake package `densort` (cmake/densortConfig.cmake.in):
# densort::core (model, dynamics, kinematics, control) and densort::engine (engine, drives, I/O),
# which links core. Public headers: cpp/include/densort (installed as include/densort);
# the private ones in cpp/src are never installed.
set(DENSORT_CORE_SOURCES
  cpp/src/rigid_body.cpp
  cpp/src/joint_drive.cpp
  cpp/src/robot_model.cpp
  cpp/src/dynamics.cpp
  cpp/src/trajectory.cpp
  cpp/src/velocity_estimator.cpp
  cpp/src/controller.cpp
  cpp/src/registry.cpp
  cpp/src/laws/computed_torque.cpp
  cpp/src/laws/ct_pid.cpp
  cpp/src/laws/position.cpp
  cpp/src/laws/pd_gravity.cpp
  cpp/src/neural_model.cpp
  cpp/src/regressor.cpp
  cpp/src/excitation.cpp
)
set(DENSORT_ENGINE_SOURCES
  cpp/src/auth.cpp
  cpp/src/plant.cpp
  cpp/src/drive.cpp
  cpp/src/scenario.cpp
  cpp/src/control_cycle.cpp
  cpp/src/simulation.cpp
  cpp/src/supervisor.cpp
  cpp/src/engine.cpp
  cpp/src/engine_config.cpp
  cpp/src/engine_cycle.cpp
  cpp/src/status.cpp
  cpp/src/pacer.cpp
  cpp/src/loop.cpp
  cpp/src/clock.cpp
  cpp/src/drives/bcap.cpp
  cpp/src/drives/stream_frame.cpp
  cpp/src/drives/link.cpp
  cpp/src/drives/stream_drive.cpp
  cpp/src/drives/bcap_drive.cpp
  cpp/src/pose.cpp
  cpp/src/kinematics.cpp
  cpp/src/spherical_arm.cpp
  cpp/src/ik.cpp
  cpp/src/closed_form_ik.cpp
  cpp/src/numerical_ik.cpp
  cpp/src/cartesian_path.cpp
  cpp/src/servo.cpp
)
set(DENSORT_SOURCES ${DENSORT_CORE_SOURCES} ${DENSORT_ENGINE_SOURCES})  # both, for the sanitizer builds

# densort/version.hpp: the version as CMake has it (generated, installed with the public headers)
set(DENSORT_GENERATED_INCLUDE ${CMAKE_CURRENT_BINARY_DIR}/generated/include)
configure_file(cmake/version.hpp.in ${DENSORT_GENERATED_INCLUDE}/densort/version.hpp @ONLY)

find_library(KDL_PARSER_LIB kdl_parser REQUIRED)  # URDF -> KDL (libkdl-parser-dev)
find_package(nlohmann_json 3 REQUIRED)            # JSON files: weights, excitations (nlohmann-json3-dev)
include(densortImportedDeps)                      # densort_deps::kdl_parser, densort_deps::sodium
if(NOT densort_deps_FOUND)
  message(FATAL_ERROR "densort: not found: ${densort_deps_MISSING} (libkdl-parser-dev, libsodium-dev)")
endif()

add_library(densort_core STATIC ${DENSORT_CORE_SOURCES})
add_library(densort_engine STATIC ${DENSORT_ENGINE_SOURCES})
add_library(densort::core ALIAS densort_core)
add_library(densort::engine ALIAS densort_engine)
set_target_properties(densort_core PROPERTIES EXPORT_NAME core OUTPUT_NAME densort_core)
set_target_properties(densort_engine PROPERTIES EXPORT_NAME engine OUTPUT_NAME densort_engine)
foreach(lib densort_core densort_engine)
  target_include_directories(${lib} PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/cpp/include>
                                           $<BUILD_INTERFACE:${DENSORT_GENERATED_INCLUDE}>
                                           $<BUILD_INTERFACE:${orocos_kdl_INCLUDE_DIRS}>
                                           $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
                                    PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/cpp/src)
  target_compile_options(${lib} PRIVATE -Wall -Wextra -Wno-deprecated-copy)
  # KDL's headers trip -Wdeprecated-copy on gcc 12; it is KDL's, not ours.
endforeach()
# The public headers include Eigen and KDL only; the rest is the static libraries' link interface.
target_link_libraries(densort_core PUBLIC Eigen3::Eigen ${orocos_kdl_LIBRARIES} Threads::Threads
                                   PRIVATE densort_deps::kdl_parser urdfdom::urdfdom_model yaml-cpp
                                           nlohmann_json::nlohmann_json)
target_link_libraries(densort_engine PUBLIC densort_core
                                     PRIVATE yaml-cpp nlohmann_json::nlohmann_json densort_deps::sodium)
# `densort`: both, the name the in-tree targets (tests, benchmarks, tools) link
add_library(densort INTERFACE)
target_link_libraries(densort INTERFACE densort_core densort_engine)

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

# ---------------------------------------------------------------- the engine's LCM I/O
# The inbound gate (size, MAC, replay, authority, validation) and the signed
# outbound messages (cpp/src/io): a library of their own, so that the tests and
# the sanitizer fuzz build reach exactly the engine's receive path.
find_package(CLI11 REQUIRED)
set(DENSORT_IO_SOURCES cpp/src/io/gate.cpp cpp/src/io/outbox.cpp cpp/src/io/local_engine.cpp)
add_library(densort_io STATIC ${DENSORT_IO_SOURCES})
add_dependencies(densort_io densort_lcmtypes)
target_include_directories(densort_io PUBLIC ${LCM_CPP_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/cpp/src)
target_link_libraries(densort_io PUBLIC densort lcm-coretypes)
target_compile_options(densort_io PRIVATE -Wall -Wextra -Wno-deprecated-copy)

# ---------------------------------------------------------------- densort-engine
add_executable(densort-engine cpp/src/engine_main.cpp)
target_link_libraries(densort-engine PRIVATE densort_io lcm-static CLI11::CLI11 Threads::Threads)
target_compile_options(densort-engine PRIVATE -Wall -Wextra -Wno-deprecated-copy)
# ---------------------------------------------------------------- densort-rc7m-emu
# the emulator's parts, each a file (cpp/apps/rc7m_emu/emulator.hpp)
add_executable(densort-rc7m-emu
  cpp/apps/rc7m_emu/main.cpp cpp/apps/rc7m_emu/options.cpp cpp/apps/rc7m_emu/emulator.cpp cpp/apps/rc7m_emu/arm.cpp
  cpp/apps/rc7m_emu/injector.cpp cpp/apps/rc7m_emu/stream_server.cpp cpp/apps/rc7m_emu/bcap_server.cpp
  cpp/apps/rc7m_emu/bcap_calls.cpp cpp/apps/rc7m_emu/bcap_slave.cpp cpp/apps/rc7m_emu/bcap_vars.cpp
  cpp/apps/rc7m_emu/bcap_formats.cpp cpp/apps/rc7m_emu/bcap_stats.cpp cpp/apps/rc7m_emu/bcap_errors.cpp
  cpp/apps/rc7m_emu/tcp_clients.cpp)
target_link_libraries(densort-rc7m-emu PRIVATE densort CLI11::CLI11 nlohmann_json::nlohmann_json Threads::Threads)
target_compile_options(densort-rc7m-emu PRIVATE -Wall -Wextra -Wno-deprecated-copy)
if(SKBUILD)  # the wheel (component python; pyproject.toml installs only it)
  install(TARGETS densort-engine densort-rc7m-emu RUNTIME DESTINATION ${SKBUILD_SCRIPTS_DIR} COMPONENT python)
  install(DIRECTORY ${LCM_PY_DIR}/densort/ DESTINATION densort/lcmtypes COMPONENT python FILES_MATCHING PATTERN "*.py")
endif()

# ---------------------------------------------------------------- install: the CMake package
# Component devel: `cmake --install BUILD --prefix P` (or --component devel from the
# development build) gives P/include/densort, P/lib/libdensort_{core,engine}.a,
# P/lib/cmake/densort/densortConfig.cmake, P/bin/densort-engine, P/bin/densort-rc7m-emu
# and P/share/densort (the shipped robot, drive, scenario and engine files).
set(DENSORT_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/densort)
set(DENSORT_INSTALL_DATADIR ${CMAKE_INSTALL_DATADIR}/densort)
install(TARGETS densort_core densort_engine EXPORT densortTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT devel
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS densort-engine densort-rc7m-emu RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT devel)
install(DIRECTORY cpp/include/densort ${DENSORT_GENERATED_INCLUDE}/densort
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT devel FILES_MATCHING PATTERN "*.hpp")
install(DIRECTORY python/densort/data/ DESTINATION ${DENSORT_INSTALL_DATADIR} COMPONENT devel
        PATTERN "__pycache__" EXCLUDE)
install(EXPORT densortTargets NAMESPACE densort:: DESTINATION ${DENSORT_INSTALL_CMAKEDIR} COMPONENT devel)
include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/densortConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/densortConfig.cmake
                              INSTALL_DESTINATION ${DENSORT_INSTALL_CMAKEDIR}
                              PATH_VARS CMAKE_INSTALL_INCLUDEDIR DENSORT_INSTALL_DATADIR)
# 0.x: a minor release may change the API, so only the same MAJOR.MINOR is compatible
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/densortConfigVersion.cmake
                                 VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/densortConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/densortConfigVersion.cmake
              cmake/densortImportedDeps.cmake
        DESTINATION ${DENSORT_INSTALL_CMAKEDIR} COMPONENT devel)

# ---------------------------------------------------------------- Python module
if(DENSORT_BUILD_PYTHON)
  find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
  find_package(pybind11 CONFIG REQUIRED)
  pybind11_add_module(_core MODULE
    cpp/bindings/module.cpp
    cpp/bindings/bind_model.cpp
    cpp/bindings/bind_control.cpp
    cpp/bindings/bind_auth.cpp
    cpp/bindings/bind_engine.cpp
    cpp/bindings/bind_ident.cpp
    cpp/bindings/bind_kinematics.cpp
    cpp/bindings/bind_ik_result.cpp
    cpp/bindings/bind_simulation.cpp
    cpp/bindings/bind_status.cpp
    cpp/bindings/bind_engine_config.cpp
  )
  target_link_libraries(_core PRIVATE densort_io)
  target_include_directories(_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/cpp/bindings)
  if(SKBUILD)
    install(TARGETS _core LIBRARY DESTINATION densort COMPONENT python)
  endif()
endif()

# ---------------------------------------------------------------- tests
if(DENSORT_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
  add_executable(densort_tests
    tests/cpp/test_main.cpp
    tests/cpp/test_dynamics.cpp
    tests/cpp/test_control.cpp
    tests/cpp/test_neural.cpp
    tests/cpp/test_drives.cpp
    tests/cpp/test_trajectory.cpp
    tests/cpp/test_safety.cpp
    tests/cpp/test_gate.cpp
    tests/cpp/test_fuzz_drives.cpp
    tests/cpp/test_ident.cpp
    tests/cpp/test_scenario.cpp
    tests/cpp/test_kinematics.cpp
    tests/cpp/test_cartesian.cpp
    tests/cpp/test_servo.cpp
  )
  target_link_libraries(densort_tests PRIVATE densort densort_io GTest::gtest ${KDL_PARSER_LIB} urdfdom::urdfdom_model ${CMAKE_DL_LIBS})
  target_compile_definitions(densort_tests PRIVATE DENSORT_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/python/densort/data")
  target_compile_options(densort_tests PRIVATE -Wno-deprecated-copy)
  include(GoogleTest)
  gtest_discover_tests(densort_tests DISCOVERY_MODE PRE_TEST)

  # The receive path and the drives' decoders again, every source compiled
  # with AddressSanitizer + UBSan (any out-of-bounds access, overflow or
  # misaligned read aborts the test). Not in `all`: tools/test builds it.
  set(DENSORT_SAN_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -O1 -g)
  add_executable(densort_sanitized_tests EXCLUDE_FROM_ALL ${DENSORT_SOURCES} ${DENSORT_IO_SOURCES}
                 tests/cpp/test_gate.cpp tests/cpp/test_fuzz_drives.cpp)
  add_dependencies(densort_sanitized_tests densort_lcmtypes)
  target_include_directories(densort_sanitized_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/cpp/include
                             ${CMAKE_CURRENT_SOURCE_DIR}/cpp/src ${orocos_kdl_INCLUDE_DIRS} ${LCM_CPP_DIR})
  target_link_libraries(densort_sanitized_tests PRIVATE Eigen3::Eigen ${orocos_kdl_LIBRARIES} ${KDL_PARSER_LIB} urdfdom::urdfdom_model
                        yaml-cpp nlohmann_json::nlohmann_json PkgConfig::SODIUM lcm-coretypes GTest::gtest_main Threads::Threads)
  target_compile_options(densort_sanitized_tests PRIVATE ${DENSORT_SAN_FLAGS} -Wno-deprecated-copy)
  target_link_options(densort_sanitized_tests PRIVATE -fsanitize=address,undefined)
  target_compile_definitions(densort_sanitized_tests PRIVATE DENSORT_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/python/densort/data")
  add_test(NAME Sanitized.ReceivePathAndDecoders COMMAND densort_sanitized_tests)
  set_tests_properties(Sanitized.ReceivePathAndDecoders PROPERTIES ENVIRONMENT "ASAN_OPTIONS=detect_leaks=1:abort_on_error=1;UBSAN_OPTIONS=print_stacktrace=1")

  # The I/O <-> RT hand-offs (densort/mailbox.hpp, and the Engine's use of them)
  # under ThreadSanitizer: any data race fails the test. Not in `all`: tools/test builds it.
  add_executable(densort_tsan_tests EXCLUDE_FROM_ALL ${DENSORT_SOURCES} tests/cpp/test_tsan_mailboxes.cpp)
  target_include_directories(densort_tsan_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/cpp/include
                             ${CMAKE_CURRENT_SOURCE_DIR}/cpp/src ${orocos_kdl_INCLUDE_DIRS})
  target_link_libraries(densort_tsan_tests PRIVATE Eigen3::Eigen ${orocos_kdl_LIBRARIES} ${KDL_PARSER_LIB} urdfdom::urdfdom_model
                        yaml-cpp nlohmann_json::nlohmann_json PkgConfig::SODIUM GTest::gtest_main Threads::Threads)
  target_compile_options(densort_tsan_tests PRIVATE -fsanitize=thread -fno-omit-frame-pointer -O1 -g -Wno-deprecated-copy)
  target_link_options(densort_tsan_tests PRIVATE -fsanitize=thread)
  target_compile_definitions(densort_tsan_tests PRIVATE DENSORT_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/python/densort/data")
  add_test(NAME Tsan.MailboxesAndEngineThreads COMMAND densort_tsan_tests)
  set_tests_properties(Tsan.MailboxesAndEngineThreads PROPERTIES ENVIRONMENT "TSAN_OPTIONS=halt_on_error=1:abort_on_error=1")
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
  add_executable(densort_bench_auth bench/bench_auth.cpp)
  target_link_libraries(densort_bench_auth PRIVATE densort_io)
  target_compile_options(densort_bench_auth PRIVATE -Wno-deprecated-copy)
  add_executable(densort_bench_sim bench/bench_sim.cpp)
  target_link_libraries(densort_bench_sim PRIVATE densort)
  target_compile_definitions(densort_bench_sim PRIVATE DENSORT_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/python/densort/data")
  target_compile_options(densort_bench_sim PRIVATE -Wno-deprecated-copy)
  add_executable(densort_bench_kinematics bench/bench_kinematics.cpp)
  target_link_libraries(densort_bench_kinematics PRIVATE densort)
  target_compile_definitions(densort_bench_kinematics PRIVATE DENSORT_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/python/densort/data")
  target_compile_options(densort_bench_kinematics PRIVATE -Wno-deprecated-copy)
endif()
