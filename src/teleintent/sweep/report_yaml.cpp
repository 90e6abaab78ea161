#include "teleintent/sweep/report_yaml.h"

#include <cmath>

namespace teleintent::sweep {

double yaml_number(const YAML::Node& n) {
  if (!n || !n.IsScalar()) return NAN;
  try {
    return n.as<double>();
  } catch (const YAML::Exception&) {
    return NAN;  // "nan" as written by tables::fmt
  }
}

}  // namespace teleintent::sweep
