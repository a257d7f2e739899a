# Run by `cmake --install` (install(SCRIPT), packaging/CMakeLists.txt): installs insat-server's systemd
# unit naming the programs under this install's prefix, and its settings files. Under the prefix /usr
# (the Debian package) the settings go to /etc, as GNUInstallDirs has it; elsewhere to PREFIX/etc.
set(_prefix "${CMAKE_INSTALL_PREFIX}")
if(_prefix STREQUAL "/usr")
  set(INSAT_SYSCONFDIR "/etc")
else()
  set(INSAT_SYSCONFDIR "${_prefix}/etc")
endif()
set(INSAT_BINDIR "${_prefix}/bin")
configure_file("${INSAT_PACKAGING_DIR}/insat-server.service.in" "${INSAT_PACKAGING_BINARY_DIR}/insat-server.service" @ONLY)
file(INSTALL DESTINATION "${_prefix}/lib/systemd/system" TYPE FILE FILES "${INSAT_PACKAGING_BINARY_DIR}/insat-server.service")
file(INSTALL DESTINATION "${INSAT_SYSCONFDIR}/insat" TYPE FILE FILES "${INSAT_PACKAGING_DIR}/server.json")
file(INSTALL DESTINATION "${INSAT_SYSCONFDIR}/default" TYPE FILE RENAME insat-server FILES "${INSAT_PACKAGING_DIR}/insat-server.default")
