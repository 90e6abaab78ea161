// Shared figure writers of the evaluations: a data file of columns and line
// figures over it, rendered by gnuplot (core/plot.h) with one series per
// method. The target and grasp evaluations describe their figures with these
// instead of writing gnuplot scripts by hand.
#pragma once
#include <string>
#include <utility>
#include <vector>

namespace teleintent::eval {

// Writes DIR/NAME: one line per row, `x[i]` then each column's i-th value
// (space-separated, NaN where a bin is empty). Columns must have x's length.
void write_columns(const std::string& dir, const std::string& name, const std::vector<double>& x,
                   const std::vector<std::vector<double>>& columns);

// One line of a figure: gnuplot's `using 1:COLUMN` (or `using XCOL:COLUMN`)
// of the figure's data file.
struct Series {
  Series(int column, std::string title, int x_column = 1, std::string style = "w lp lw 2")
      : column(column), title(std::move(title)), x_column(x_column), style(std::move(style)) {}
  int column;
  std::string title;
  int x_column;
  std::string style;  // gnuplot's "with" clause and its options
};

// A line figure DIR/NAME.png (script DIR/NAME.gp) over the data file `data`.
struct LineFigure {
  LineFigure(std::string name, std::string data, std::string title, std::string xlabel, std::string ylabel,
             std::string yrange = "[0:1.05]", std::string xrange = "")
      : name(std::move(name)), data(std::move(data)), title(std::move(title)), xlabel(std::move(xlabel)),
        ylabel(std::move(ylabel)), yrange(std::move(yrange)), xrange(std::move(xrange)) {}
  std::string name, data, title, xlabel, ylabel;
  std::string yrange;  // empty: gnuplot's default
  std::string xrange;  // empty: gnuplot's default
  std::string key = "bottom right";
  std::string extra_setup;   // gnuplot lines before `plot` (e.g. "set size square")
  std::string extra_before;  // plot clauses before the series (e.g. a reference line), without the comma
  std::string extra_after;   // plot clauses after the series, without the comma
  std::vector<Series> series;
};

// The centres (b + 0.5) / bins of `bins` normalised-time bins (the x column of the curves).
std::vector<double> bin_centres(int bins);
// One series per method: column first_column + m titled titles[m].
void add_method_series(LineFigure& f, int first_column, const std::vector<std::string>& titles);

// The gnuplot script of `f` (what render_lines runs; tested).
std::string line_script(const LineFigure& f);
// Renders `f` into DIR; returns DIR/NAME.png.
std::string render_lines(const std::string& dir, const LineFigure& f);

}  // namespace teleintent::eval
