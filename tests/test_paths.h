#pragma once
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
}  // namespace insat::test
