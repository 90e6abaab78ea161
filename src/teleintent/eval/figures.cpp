#include "teleintent/eval/figures.h"

#include <sstream>

#include "teleintent/core/error.h"
#include "teleintent/core/plot.h"
#include "teleintent/core/run_dir.h"

namespace teleintent::eval {

void write_columns(const std::string& dir, const std::string& name, const std::vector<double>& x,
                   const std::vector<std::vector<double>>& columns) {
  std::ostringstream dat;
  for (size_t i = 0; i < x.size(); ++i) {
    dat << x[i];
    for (const auto& c : columns) {
      if (c.size() != x.size()) throw Error(dir + "/" + name + ": a column has " + std::to_string(c.size()) +
                                            " values, expected " + std::to_string(x.size()));
      dat << ' ' << c[i];
    }
    dat << '\n';
  }
  write_file_atomic(dir + "/" + name, dat.str());
}

std::vector<double> bin_centres(int bins) {
  std::vector<double> x;
  for (int b = 0; b < bins; ++b) x.push_back((b + 0.5) / bins);
  return x;
}

void add_method_series(LineFigure& f, int first_column, const std::vector<std::string>& titles) {
  for (size_t m = 0; m < titles.size(); ++m) f.series.push_back({first_column + static_cast<int>(m), titles[m]});
}

std::string line_script(const LineFigure& f) {
  std::string s = "set terminal pngcairo size 900,600 font ',11' noenhanced\nset grid\nset key " + f.key + "\n";
  s += "set output '" + plot::text(f.name) + ".png'\nset title '" + plot::text(f.title) + "'\n" + f.extra_setup;
  s += "set xlabel '" + plot::text(f.xlabel) + "'\nset ylabel '" + plot::text(f.ylabel) + "'\n";
  if (!f.xrange.empty()) s += "set xrange " + f.xrange + "\n";
  if (!f.yrange.empty()) s += "set yrange " + f.yrange + "\n";
  s += "plot ";
  if (!f.extra_before.empty()) s += f.extra_before + ", ";
  for (size_t i = 0; i < f.series.size(); ++i) {
    const auto& r = f.series[i];
    s += (i == 0 ? "'" + plot::text(f.data) + "'" : std::string("''")) + " u " + std::to_string(r.x_column) + ":" +
         std::to_string(r.column) + " " + r.style + " title '" + plot::text(r.title) + "'";
    if (i + 1 < f.series.size()) s += ", ";
  }
  if (!f.extra_after.empty()) s += ", " + f.extra_after;
  return s + "\n";
}

std::string render_lines(const std::string& dir, const LineFigure& f) {
  plot::render(dir, f.name, line_script(f));
  return dir + "/" + f.name + ".png";
}

}  // namespace teleintent::eval
