#pragma once
// What the fuzz targets share: the source tree's scenario folder (seeds name its scenarios).
#include <string>

#include "test_paths.h"

namespace insat::fuzz {
inline std::string SourceDir() { return test::SourceDir().string(); }
inline std::string ScenarioDir() { return (test::SourceDir() / "configs" / "scenarios").string(); }
}  // namespace insat::fuzz
