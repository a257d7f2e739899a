# LCM message types of package `insat` (docs/messages.md). lcm-gen runs at build time:
#   C++  → ${CMAKE_CURRENT_BINARY_DIR}/insat/*.hpp   (target insat_lcmtypes: include + link LCM),
#          their string decoding hardened against lengths <= 0 (harden_decode.cmake)
#   Java → ${CMAKE_CURRENT_BINARY_DIR}/insat_lcmtypes.jar   (for lcm-spy: scripts/lcm-spy)
file(GLOB INSAT_LCM_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.lcm)

set(_cpp_out ${CMAKE_CURRENT_BINARY_DIR})
set(_headers)
foreach(_lcm IN LISTS INSAT_LCM_FILES)
  get_filename_component(_type ${_lcm} NAME_WE)
  list(APPEND _headers ${_cpp_out}/insat/${_type}.hpp)
endforeach()
add_custom_command(
  OUTPUT ${_headers}
  COMMAND ${LCM_GEN} --cpp --cpp-hpath ${_cpp_out} ${INSAT_LCM_FILES}
  COMMAND ${CMAKE_COMMAND} -DDIR=${_cpp_out}/insat -P ${CMAKE_CURRENT_SOURCE_DIR}/harden_decode.cmake
  DEPENDS ${INSAT_LCM_FILES} ${CMAKE_CURRENT_SOURCE_DIR}/harden_decode.cmake
  COMMENT "lcm-gen: C++ headers of the insat message types")
add_custom_target(insat_lcmtypes_cpp DEPENDS ${_headers})

add_library(insat_lcmtypes INTERFACE)
add_dependencies(insat_lcmtypes insat_lcmtypes_cpp)
target_include_directories(insat_lcmtypes INTERFACE $<BUILD_INTERFACE:${_cpp_out}> $<INSTALL_INTERFACE:${INSAT_INSTALL_INCLUDEDIR}/lcmtypes>)
set_target_properties(insat_lcmtypes PROPERTIES EXPORT_NAME lcmtypes)
set(INSAT_LCMTYPES_HEADERS ${_headers} PARENT_SCOPE)
target_link_libraries(insat_lcmtypes INTERFACE ${LCM_LIBRARIES})

# Java types jar for lcm-spy (Debian's lcm-spy script fails on JDK 17; scripts/lcm-spy runs Spy itself).
set(_java_src ${CMAKE_CURRENT_BINARY_DIR}/java)
set(_java_classes ${CMAKE_CURRENT_BINARY_DIR}/java_classes)
set(INSAT_LCMTYPES_JAR ${CMAKE_CURRENT_BINARY_DIR}/insat_lcmtypes.jar PARENT_SCOPE)
add_custom_command(
  OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/insat_lcmtypes.jar
  COMMAND ${CMAKE_COMMAND} -E rm -rf ${_java_src} ${_java_classes}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${_java_src} ${_java_classes}
  COMMAND ${LCM_GEN} --java --jpath ${_java_src} ${INSAT_LCM_FILES}
  COMMAND ${Java_JAVAC_EXECUTABLE} -nowarn -encoding UTF-8 -cp ${LCM_JAR} -d ${_java_classes} ${_java_src}/insat/*.java
  COMMAND ${Java_JAR_EXECUTABLE} cf ${CMAKE_CURRENT_BINARY_DIR}/insat_lcmtypes.jar -C ${_java_classes} .
  DEPENDS ${INSAT_LCM_FILES}
  COMMENT "lcm-gen + javac: insat_lcmtypes.jar (for lcm-spy)")
add_custom_target(insat_lcmtypes_java ALL DEPENDS ${CMAKE_CURRENT_BINARY_DIR}/insat_lcmtypes.jar)
