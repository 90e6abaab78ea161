// JSON output through nlohmann/json (Debian nlohmann-json3-dev): key order as
// inserted, non-finite numbers as null (JSON has no NaN), strings made valid
// UTF-8 (invalid bytes replaced), numbers rounded to a given number of
// decimals so that files stay readable. Every JSON file the project writes
// goes through here or through the library directly, never by string
// concatenation.
#pragma once
#include <nlohmann/json.hpp>

#include <string>
#include <utility>
#include <vector>

namespace teleintent::json {

using Json = nlohmann::ordered_json;

// `v` rounded to `decimals` decimals; null when not finite.
Json number(double v, int decimals = 6);
// [lo, hi] as two rounded numbers.
Json pair(double lo, double hi, int decimals = 6);
// The document as text: `indent` spaces per level (-1: one line), a final newline.
std::string text(const Json& j, int indent = 2);
// `s` as a JSON string's contents, without the quotes (invalid UTF-8 replaced).
std::string escape(const std::string& s);
// A parse or conversion error of the library without its id prefix
// ("[json.exception.parse_error.101] "): the position and what was read,
// for a one-line message that names the file or line itself.
std::string error_text(const nlohmann::json::exception& e);
// The top-level numbers of a JSON object (others skipped; null as NaN), in
// file order; a DataError naming `where` when the text is not a JSON object.
std::vector<std::pair<std::string, double>> top_level_numbers(const std::string& text, const std::string& where);

}  // namespace teleintent::json
