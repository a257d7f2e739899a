# Install rules, the exported CMake package (find_package(insat): insat::core, insat::workers,
# insat::service, insat::task_client, insat::lcmtypes), the systemd unit of insat-server, and the
# Debian package (CPack; scripts/package). Layout: docs/ARCHITECTURE.md, "Install".
include(CMakePackageConfigHelpers)

# ---- Programs and libraries ------------------------------------------------------------------
install(TARGETS insat-plan insat-server insat-client insat-bridge insat-inspect insat-render
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
install(TARGETS insat_core insat_workers insat_service insat_task_client insat_lcmtypes
        EXPORT insatTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT development
        INCLUDES DESTINATION ${INSAT_INSTALL_INCLUDEDIR})

# ---- Public headers: include/insat/<dir>/… as in this tree ("core/search/insat_planner.h") -----
foreach(_dir core workers server)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/${_dir}/ DESTINATION ${INSAT_INSTALL_INCLUDEDIR}/${_dir}
          COMPONENT development FILES_MATCHING PATTERN "*.h")
endforeach()
install(FILES ${PROJECT_SOURCE_DIR}/client/task_client.h DESTINATION ${INSAT_INSTALL_INCLUDEDIR}/client
        COMPONENT development)
# The generated LCM headers ("insat/plan_t.hpp"), the types jar (lcm-spy, Java clients), the .lcm files.
install(FILES ${INSAT_LCMTYPES_HEADERS} DESTINATION ${INSAT_INSTALL_INCLUDEDIR}/lcmtypes/insat COMPONENT development)
install(FILES ${INSAT_LCMTYPES_JAR} DESTINATION ${CMAKE_INSTALL_DATADIR}/java COMPONENT runtime)
file(GLOB _lcm_files ${PROJECT_SOURCE_DIR}/lcmtypes/*.lcm)
install(FILES ${_lcm_files} DESTINATION ${INSAT_INSTALL_DATADIR}/lcmtypes COMPONENT development)

# ---- Data: robots and scenarios (DataDirectory() finds them from the programs), docs ----------
install(DIRECTORY ${PROJECT_SOURCE_DIR}/configs/robots ${PROJECT_SOURCE_DIR}/configs/scenarios
                  ${PROJECT_SOURCE_DIR}/configs/variants
        DESTINATION ${INSAT_INSTALL_DATADIR} COMPONENT runtime)
file(GLOB _docs ${PROJECT_SOURCE_DIR}/docs/*.md)
install(FILES ${PROJECT_SOURCE_DIR}/README.md ${_docs} DESTINATION ${CMAKE_INSTALL_DATAROOTDIR}/doc/insat COMPONENT runtime)
install(PROGRAMS ${PROJECT_SOURCE_DIR}/packaging/insat-lcm-spy DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)

# ---- insat-server as a systemd service (installed, not enabled) -------------------------------
# At install time, so that the unit names the programs where they are (cmake --install --prefix P,
# or the package's /usr): install_service.cmake.
install(CODE "set(INSAT_PACKAGING_DIR \"${PROJECT_SOURCE_DIR}/packaging\")
set(INSAT_PACKAGING_BINARY_DIR \"${CMAKE_CURRENT_BINARY_DIR}\")" COMPONENT runtime)
install(SCRIPT ${PROJECT_SOURCE_DIR}/packaging/install_service.cmake COMPONENT runtime)

# ---- The CMake package ----------------------------------------------------------------------
install(EXPORT insatTargets NAMESPACE insat:: DESTINATION ${INSAT_INSTALL_CMAKEDIR} COMPONENT development)
configure_package_config_file(insatConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/insatConfig.cmake
                              INSTALL_DESTINATION ${INSAT_INSTALL_CMAKEDIR}
                              PATH_VARS INSAT_INSTALL_DATADIR INSAT_INSTALL_INCLUDEDIR)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/insatConfigVersion.cmake
                                 VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/insatConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/insatConfigVersion.cmake
        DESTINATION ${INSAT_INSTALL_CMAKEDIR} COMPONENT development)

# ---- The Debian package (scripts/package → build/insat_<version>_amd64.deb) -----------------
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME insat)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_CONTACT "INSAT planning server developers <insat@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "INSAT planning server: torque-limited manipulation planning through contact")
set(CPACK_PACKAGE_DESCRIPTION "Interleaved search and trajectory optimization (INSAT) for torque-limited robot arms \
that brace against their surroundings: the planner library (CMake package insat), insat-plan, the LCM planning \
service insat-server (systemd unit, not enabled), insat-client, the robot bridge insat-bridge, and the paper's scenarios.")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE amd64)
# What find_package(insat) finds (insatConfig.cmake) and what insat-render loads at run time (Mesa's
# software EGL); the shared libraries the programs link are added by dpkg-shlibdeps (below).
set(CPACK_DEBIAN_PACKAGE_DEPENDS
    "libmujoco-dev, libqhull-dev, libeigen3-dev, nlohmann-json3-dev, libfmt-dev, coinor-libipopt-dev, libompl-dev, \
liblcm-dev, liblcm-java, libglib2.0-dev, libsqlite3-dev, libegl-mesa0, libgl1-mesa-dri, pkg-config")
# The shared libraries the programs link, as dpkg-shlibdeps finds them, are added to these.
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_SUGGESTS "default-jre, liblcm-bin")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA ${PROJECT_SOURCE_DIR}/packaging/conffiles)
set(CPACK_OUTPUT_FILE_PREFIX ${PROJECT_BINARY_DIR})
include(CPack)
