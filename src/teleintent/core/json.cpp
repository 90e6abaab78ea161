#include "teleintent/core/json.h"

#include <cmath>

#include "teleintent/core/error.h"

namespace teleintent::json {

Json number(double v, int decimals) {
  if (!std::isfinite(v)) return nullptr;
  const double scale = std::pow(10.0, decimals);
  const double r = std::round(v * scale) / scale;
  return std::isfinite(r) ? r : v;  // |v| beyond 1e302: no rounding needed
}

Json pair(double lo, double hi, int decimals) { return Json::array({number(lo, decimals), number(hi, decimals)}); }

std::string text(const Json& j, int indent) { return j.dump(indent, ' ', false, Json::error_handler_t::replace) + "\n"; }

std::string escape(const std::string& s) {
  const std::string q = Json(s).dump(-1, ' ', false, Json::error_handler_t::replace);
  return q.substr(1, q.size() - 2);
}

std::string error_text(const nlohmann::json::exception& e) {
  std::string s = e.what();
  if (s.rfind("[json.exception.", 0) == 0)
    if (const size_t close = s.find("] "); close != std::string::npos) s.erase(0, close + 2);
  return s;
}

std::vector<std::pair<std::string, double>> top_level_numbers(const std::string& text, const std::string& where) {
  Json j;
  try {
    j = Json::parse(text);
  } catch (const Json::exception& e) {
    throw DataError(where + ": not JSON: " + error_text(e));
  }
  if (!j.is_object()) throw DataError(where + ": expected a JSON object");
  std::vector<std::pair<std::string, double>> out;
  for (const auto& [k, v] : j.items())
    if (v.is_number()) out.emplace_back(k, v.get<double>());
    else if (v.is_null()) out.emplace_back(k, NAN);
  return out;
}

}  // namespace teleintent::json
