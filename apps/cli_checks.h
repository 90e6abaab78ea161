// Option checks shared by both command-line front ends (teleintent and
// teleintent_ros), header-only so that the ROS node need not link the CLI's
// common.cpp. Each returns CLI11's error text in the form the config checks
// use: "expected ..., got '...'".
#pragma once
#include <CLI/CLI.hpp>

#include <cmath>
#include <cstdint>
#include <string>

namespace teleintent::cli {

// A number option: finite (CLI::Range lets NaN through) and in [lo, hi].
inline CLI::Validator finite_range(double lo, double hi) {
  return CLI::Validator(
      [lo, hi](std::string& s) -> std::string {
        double v = 0;
        if (!CLI::detail::lexical_cast(s, v) || !std::isfinite(v) || v < lo || v > hi)
          return "expected a number in [" + CLI::detail::to_string(lo) + ", " + CLI::detail::to_string(hi) + "], got '" + s + "'";
        return "";
      },
      "FLOAT in [" + CLI::detail::to_string(lo) + " - " + CLI::detail::to_string(hi) + "]");
}

// An integer option in [lo, hi]. CLI::Range says "Value abc not in range",
// as if a word were a number out of range.
inline CLI::Validator int_range(int64_t lo, int64_t hi) {
  return CLI::Validator(
      [lo, hi](std::string& s) -> std::string {
        int64_t v = 0;
        if (!CLI::detail::lexical_cast(s, v) || v < lo || v > hi)
          return "expected an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got '" + s + "'";
        return "";
      },
      "INT in [" + std::to_string(lo) + " - " + std::to_string(hi) + "]");
}

// A path or name option: not empty (an empty value would read as "not given").
inline CLI::Validator non_empty() {
  return CLI::Validator([](std::string& s) { return s.empty() ? std::string("expected a value, got ''") : std::string(); },
                        "");
}

}  // namespace teleintent::cli
