# Run after lcm-gen on its headers (cmake -DDIR=<build>/lcmtypes/insat -P harden_decode.cmake): LCM 1.3's generated decode
# checks a string's length field only against the bytes left, so a length <= 0 reaches
# `assign(p, len - 1)`: std::length_error for 0 and -1, signed overflow (undefined behaviour) for
# INT_MIN, found by tests/fuzz (fuzz_service_messages). A valid string's length counts its NUL, so
# it is >= 1: the check becomes `len <= 0 || len > maxlen - pos`.
file(GLOB headers "${DIR}/*.hpp")
foreach(header IN LISTS headers)
  file(READ "${header}" text)
  string(REGEX REPLACE "if\\((__[A-Za-z0-9_]+_len(__)?) > maxlen - pos\\) return -1;"
         "if(\\1 <= 0 || \\1 > maxlen - pos) return -1;  /* hardened: lcmtypes/harden_decode.cmake */"
         hardened "${text}")
  if(NOT hardened STREQUAL text)
    file(WRITE "${header}" "${hardened}")
  endif()
endforeach()
