#pragma once
// What the fuzz targets share: the source tree's scenario folder (seeds name its scenarios).
#include <string>

namespace insat::fuzz {
inline std::string SourceDir() { return INSAT_SOURCE_DIR; }
inline std::string ScenarioDir() { return SourceDir() + "/configs/scenarios"; }
}  // namespace insat::fuzz
