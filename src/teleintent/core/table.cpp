#include "teleintent/core/table.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "teleintent/core/error.h"
#include "teleintent/core/json.h"

namespace teleintent::tables {

std::string fmt(double v, int decimals) {
  if (!std::isfinite(v)) return "nan";
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", decimals, v);
  return b;
}
std::string pct(double v, int decimals) { return fmt(100.0 * v, decimals); }

std::string json_escape(const std::string& s) { return teleintent::json::escape(s); }

namespace {
// A Markdown table cell: a '|' escaped and a line break made a space, so that
// a label from the user's data (a sweep label, an episode name) keeps its row.
std::string md_cell(const std::string& s) {
  std::string o;
  for (char c : s) o += c == '|' ? std::string("\\|") : c == '\n' || c == '\r' ? std::string(" ") : std::string(1, c);
  return o;
}
}  // namespace

std::string Table::markdown() const {
  std::string o = "### " + title + "\n\n|";
  for (const auto& h : header) o += " " + md_cell(h) + " |";
  o += "\n|";
  for (size_t i = 0; i < header.size(); ++i) o += "---|";
  o += "\n";
  for (const auto& r : rows) {
    o += "|";
    for (const auto& c : r) o += " " + md_cell(c) + " |";
    o += "\n";
  }
  if (!note.empty()) o += "\n" + note + "\n";
  return o;
}

std::string Table::csv() const {
  auto cell = [](const std::string& s) {
    if (s.find_first_of(",\"\n") == std::string::npos) return s;
    std::string q = "\"";
    for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
    return q + "\"";
  };
  std::string o;
  for (size_t i = 0; i < header.size(); ++i) o += (i ? "," : "") + cell(header[i]);
  o += "\n";
  for (const auto& r : rows) {
    for (size_t i = 0; i < r.size(); ++i) o += (i ? "," : "") + cell(r[i]);
    o += "\n";
  }
  return o;
}

std::string Table::json() const {
  teleintent::json::Json rows_j = teleintent::json::Json::array();
  for (const auto& row : rows) {
    teleintent::json::Json r = teleintent::json::Json::object();
    for (size_t i = 0; i < header.size() && i < row.size(); ++i) {
      // a cell that is a plain decimal number is a JSON number ("nan": null), any other a string
      const std::string& v = row[i];
      char* end = nullptr;
      const double x = std::strtod(v.c_str(), &end);
      const bool decimal = !v.empty() && end == v.c_str() + v.size() &&
                           v.find_first_not_of("0123456789+-.eE") == std::string::npos;
      if (v == "nan") r[header[i]] = nullptr;
      else if (decimal && std::isfinite(x) && v.find_first_of(".eE") == std::string::npos)
        r[header[i]] = std::strtoll(v.c_str(), nullptr, 10);
      else if (decimal && std::isfinite(x))
        r[header[i]] = x;
      else r[header[i]] = v;
    }
    rows_j.push_back(std::move(r));
  }
  return teleintent::json::text(teleintent::json::Json{{"title", title}, {"note", note}, {"rows", std::move(rows_j)}}, 1);
}

void Table::write(const std::string& dir, const std::string& name) const {
  write_file_atomic(dir + "/" + name + ".md", markdown());
  write_file_atomic(dir + "/" + name + ".csv", csv());
  write_file_atomic(dir + "/" + name + ".json", json());
}

std::vector<std::string> write_tables(const std::string& dir, const std::vector<Table>& tables,
                                      const std::vector<std::string>& names) {
  if (tables.size() != names.size()) throw Error("write_tables: " + std::to_string(tables.size()) + " tables, " +
                                                 std::to_string(names.size()) + " names");
  std::vector<std::string> files;
  for (size_t i = 0; i < tables.size(); ++i) {
    tables[i].write(dir, names[i]);
    for (const char* ext : {".md", ".csv", ".json"}) files.push_back(dir + "/" + names[i] + ext);
  }
  return files;
}

}  // namespace teleintent::tables
