// Result tables written side by side as Markdown, CSV and JSON (BRIEF §5),
// and the number formats of every report (eval, sweeps, reproduce, bench).
#pragma once
#include <string>
#include <vector>

namespace teleintent::tables {

struct Table {
  std::string title;
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  std::string note;  // printed under the Markdown table

  std::string markdown() const;
  std::string csv() const;
  std::string json() const;
  // Writes DIR/NAME.md, DIR/NAME.csv and DIR/NAME.json (atomically).
  void write(const std::string& dir, const std::string& name) const;
};

// Writes each table as DIR/<name>.{md,csv,json} (names parallel to tables);
// returns the files written, in order.
std::vector<std::string> write_tables(const std::string& dir, const std::vector<Table>& tables,
                                      const std::vector<std::string>& names);

std::string fmt(double v, int decimals = 1);
std::string pct(double v, int decimals = 1);  // 0.811 -> "81.1"
std::string json_escape(const std::string& s);

}  // namespace teleintent::tables
