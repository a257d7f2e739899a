cmake_minimum_required(VERSION 3.25)
project(insat_planning_server VERSION 0.1.0 LANGUAGES C CXX)

# INSAT planning server: torque-limited manipulation planning through contact
# (Natarajan et al., INSAT for torque-limited manipulation; see docs/ARCHITECTURE.md).

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
add_compile_options(-Wall -Wextra)
# Install layout (docs/ARCHITECTURE.md, "Install"): bin/, lib/, include/insat/, share/insat/.
include(GNUInstallDirs)
set(INSAT_INSTALL_INCLUDEDIR ${CMAKE_INSTALL_INCLUDEDIR}/insat)
set(INSAT_INSTALL_DATADIR ${CMAKE_INSTALL_DATADIR}/insat)
set(INSAT_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/insat)

option(INSAT_BUILD_TESTS "Build the Catch2 test suite" ON)
# libFuzzer targets (tests/fuzz): clang only; scripts/fuzz configures a build with it.
option(INSAT_BUILD_FUZZERS "Build the libFuzzer targets (clang, -fsanitize=fuzzer)" OFF)

# ---- Dependencies: Debian packages, installed by scripts/setup -------------------------------
# Each is found explicitly and a missing one fails with the Debian package that provides it.
function(insat_require found_var package_name)
  if(NOT ${found_var})
    message(FATAL_ERROR "Missing dependency: install the Debian package '${package_name}' "
                        "(scripts/setup installs everything).")
  endif()
endfunction()

find_package(PkgConfig QUIET)
insat_require(PkgConfig_FOUND pkg-config)

find_package(mujoco QUIET)
insat_require(mujoco_FOUND libmujoco-dev)
# Debian's mujocoConfig.cmake lists /usr/include/libqhull_r/ among its include directories.
get_target_property(_mujoco_includes mujoco::mujoco INTERFACE_INCLUDE_DIRECTORIES)
foreach(_dir IN LISTS _mujoco_includes)
  if(NOT EXISTS "${_dir}")
    message(FATAL_ERROR "mujoco::mujoco needs '${_dir}': install the Debian package 'libqhull-dev'.")
  endif()
endforeach()

find_package(Eigen3 3.3 QUIET NO_MODULE)
insat_require(Eigen3_FOUND libeigen3-dev)

find_package(fmt QUIET)
insat_require(fmt_FOUND libfmt-dev)

find_package(CLI11 QUIET)
insat_require(CLI11_FOUND libcli11-dev)

find_package(nlohmann_json QUIET)
insat_require(nlohmann_json_FOUND nlohmann-json3-dev)

pkg_check_modules(IPOPT QUIET IMPORTED_TARGET ipopt)
insat_require(IPOPT_FOUND coinor-libipopt-dev)

# OMPL 1.5 (Debian): RRT-Connect of the baseline planner.
# Only libompl itself is linked: OMPL_LIBRARIES also names boost's unversioned .so files, which
# Debian ships only in the boost -dev packages (libompl.so records its boost runtime libraries).
find_package(ompl QUIET)
insat_require(OMPL_FOUND libompl-dev)
find_library(INSAT_OMPL_LIBRARY NAMES ompl PATHS ${OMPL_LIBRARY_DIRS} NO_DEFAULT_PATH)
insat_require(INSAT_OMPL_LIBRARY libompl-dev)

find_package(Threads REQUIRED)

# insat-render: EGL (an OpenGL context without a window system; at run time Mesa's libegl-mesa0 and
# libgl1-mesa-dri give the software rasterizer) and libpng.
find_package(OpenGL QUIET COMPONENTS EGL)
insat_require(OpenGL_EGL_FOUND libegl-dev)
find_package(PNG QUIET)
insat_require(PNG_FOUND libpng-dev)

# LCM 1.3.1 (Debian): no CMake package; pkg-config needs libglib2.0-dev.
pkg_check_modules(LCM QUIET lcm)
insat_require(LCM_FOUND "liblcm-dev and libglib2.0-dev")
find_program(LCM_GEN lcm-gen)
insat_require(LCM_GEN liblcm-bin)
find_file(LCM_JAR lcm.jar PATHS /usr/share/java NO_DEFAULT_PATH)
insat_require(LCM_JAR liblcm-java)
find_package(Java 11 QUIET COMPONENTS Development)
insat_require(Java_FOUND default-jdk-headless)

if(INSAT_BUILD_TESTS)
  find_package(Catch2 2 QUIET)
  insat_require(Catch2_FOUND catch2)
endif()

add_subdirectory(lcmtypes)
add_subdirectory(core)
add_subdirectory(workers)
add_subdirectory(server)
add_subdirectory(client)

add_subdirectory(packaging)

if(INSAT_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(INSAT_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "INSAT_BUILD_FUZZERS needs clang (libFuzzer): scripts/fuzz configures it.")
  endif()
  add_subdirectory(tests/fuzz)
endif()
