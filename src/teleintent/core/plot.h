// gnuplot driver: every plot is written as data + a .gp script beside the
// PNG, so users can restyle and re-render with `gnuplot NAME.gp`. gnuplot
// runs from an argument vector (core/process.h), never through a shell.
#pragma once
#include <string>

namespace teleintent::plot {

// Writes `script` to DIR/NAME.gp (the script must hold `set output 'NAME.png'`, whose
// PNG reaches that name only complete, through a temporary, and may read
// data files the caller wrote into DIR) and runs gnuplot in DIR. Throws IoError
// when gnuplot is missing or fails.
void render(const std::string& dir, const std::string& name, const std::string& script);
bool gnuplot_available();

// A file-name component made from data (an episode name): letters, digits,
// '_', '-' and '.' kept, anything else '_', no leading '.', at most 80
// characters; a name that had to change gets '-' and 8 hex digits of its hash.
std::string file_name(const std::string& s);
// Text for inside a single-quoted gnuplot string: quotes doubled, control
// characters and backquotes (command substitution) blanked.
std::string text(const std::string& s);

}  // namespace teleintent::plot
