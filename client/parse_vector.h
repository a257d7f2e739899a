#pragma once
// Joint values from the command line: "q1 q2 … qN" (spaces or commas), every token a finite number.

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include <fmt/format.h>

namespace insat {

/// Throws std::invalid_argument naming `what` (the option) and the bad token, or that none was given.
inline std::vector<double> ParseVector(std::string text, const char* what) {
  for (char& c : text) {
    if (c == ',') c = ' ';
  }
  std::vector<double> v;
  size_t pos = 0;
  while ((pos = text.find_first_not_of(" \t", pos)) != std::string::npos) {
    const size_t end = text.find_first_of(" \t", pos);
    const std::string token = text.substr(pos, end == std::string::npos ? std::string::npos : end - pos);
    pos = end;
    size_t used = 0;
    double value = 0.0;
    try {
      value = std::stod(token, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != token.size() || !std::isfinite(value)) throw std::invalid_argument(fmt::format("{}: '{}' is not a finite number", what, token));
    v.push_back(value);
    if (pos == std::string::npos) break;
  }
  if (v.empty()) throw std::invalid_argument(fmt::format("{} needs joint values", what));
  return v;
}

}  // namespace insat
