// A sweep or profile file is read with its --set overrides applied; a bad key
// that an override gave is named as typed, not after the file (the
// attribution rule of config::attribute_error, shared by sweep and reproduce).
#pragma once
#include <string>
#include <vector>

#include "teleintent/core/config.h"
#include "teleintent/core/error.h"

namespace teleintent::sweep {

// Runs parse(); a ConfigError "PATH: <marker>'..." is re-attributed.
template <class F>
auto naming_overrides(const std::string& path, const std::vector<std::string>& overrides, const std::string& marker,
                      F&& parse) -> decltype(parse()) {
  try {
    return parse();
  } catch (const ConfigError& e) {
    const std::string what = e.what(), prefix = path + ": ";
    if (what.rfind(prefix + marker, 0) != 0) throw;
    throw ConfigError(config::attribute_error(what.substr(prefix.size()), path, overrides));
  }
}

}  // namespace teleintent::sweep
