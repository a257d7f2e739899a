#pragma once
#include <cstdlib>
#include <filesystem>
#include <string>

namespace insat::test {
inline std::filesystem::path SourceDir() { return INSAT_SOURCE_DIR; }
inline std::string ScenarioPath(const std::string& name) {
  return (SourceDir() / "configs" / "scenarios" / (name + ".xml")).string();
}
inline std::string TestModelPath(const std::string& name) {
  return (SourceDir() / "tests" / "models" / (name + ".xml")).string();
}
/// A wait for planning to finish, `seconds` in the normal build: × INSAT_TEST_TIME_SCALE where that is
/// set (scripts/check-sanitizers sets it: the planner runs several times slower under a sanitizer).
/// Waits that test promptness (a cancel, a stop) are not scaled.
inline double Scaled(double seconds) {
  const char* scale = std::getenv("INSAT_TEST_TIME_SCALE");
  const double k = scale ? std::atof(scale) : 1.0;
  return seconds * (k > 1.0 ? k : 1.0);
}
}  // namespace insat::test
