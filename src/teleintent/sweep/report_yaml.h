// Reading numbers back from the YAML/JSON results that the reproduction's
// stages wrote (results.json, table JSON), for the report's tables.
#pragma once
#include <yaml-cpp/yaml.h>

namespace teleintent::sweep {

// A scalar as a number; NaN when the node is absent, not a scalar or not a
// number ("nan" as tables::fmt writes it).
double yaml_number(const YAML::Node& n);

}  // namespace teleintent::sweep
