// gnuplot driver: every plot is written as data + a .gp script beside the
// PNG, so users can restyle and re-render with `gnuplot NAME.gp`.
#pragma once
#include <string>

namespace teleintent::plot {

// Writes `script` to DIR/NAME.gp (the script must write NAME.png and may read
// data files the caller wrote into DIR) and runs gnuplot in DIR. Throws IoError
// when gnuplot is missing or fails.
void render(const std::string& dir, const std::string& name, const std::string& script);
bool gnuplot_available();

}  // namespace teleintent::plot
