#include "teleintent/core/table.h"

#include <cmath>
#include <cstdio>

#include "teleintent/core/error.h"

namespace teleintent::tables {

std::string fmt(double v, int decimals) {
  if (!std::isfinite(v)) return "nan";
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", decimals, v);
  return b;
}
std::string pct(double v, int decimals) { return fmt(100.0 * v, decimals); }

std::string json_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\', o += c;
    else if (c == '\n') o += "\\n";
    else if (static_cast<unsigned char>(c) < 0x20) {
      char b[8];
      std::snprintf(b, sizeof b, "\\u%04x", c);
      o += b;
    } else o += c;
  }
  return o;
}

std::string Table::markdown() const {
  std::string o = "### " + title + "\n\n|";
  for (const auto& h : header) o += " " + h + " |";
  o += "\n|";
  for (size_t i = 0; i < header.size(); ++i) o += "---|";
  o += "\n";
  for (const auto& r : rows) {
    o += "|";
    for (const auto& c : r) o += " " + c + " |";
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
  std::string o = "{\"title\": \"" + json_escape(title) + "\", \"note\": \"" + json_escape(note) + "\", \"rows\": [";
  for (size_t r = 0; r < rows.size(); ++r) {
    o += r ? ",\n  {" : "\n  {";
    for (size_t i = 0; i < header.size() && i < rows[r].size(); ++i) {
      const std::string& v = rows[r][i];
      char* end = nullptr;
      std::strtod(v.c_str(), &end);
      const bool number = !v.empty() && end == v.c_str() + v.size() && v != "nan";
      o += (i ? ", " : "") + std::string("\"") + json_escape(header[i]) + "\": " +
           (number ? v : v == "nan" ? std::string("null") : "\"" + json_escape(v) + "\"");
    }
    o += "}";
  }
  return o + "\n]}\n";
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
