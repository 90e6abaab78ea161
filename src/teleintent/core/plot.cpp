#include "teleintent/core/plot.h"

#include <cctype>
#include <filesystem>

#include "teleintent/core/error.h"
#include "teleintent/core/hash.h"
#include "teleintent/core/process.h"

namespace teleintent::plot {

bool gnuplot_available() { return program_available("gnuplot"); }

void render(const std::string& dir, const std::string& name, const std::string& script) {
  const std::string gp = (std::filesystem::path(dir) / (name + ".gp")).string();
  const std::string log = gp + ".log";
  write_file_atomic(gp, script);
  if (!gnuplot_available()) throw IoError("gnuplot not found (install gnuplot-nox): cannot render " + gp);
  ProcessOptions o;
  o.cwd = dir;
  o.stderr_path = log;
  if (run_process({"gnuplot", name + ".gp"}, o).status != 0) throw IoError(gp + ": gnuplot failed (see " + log + ")");
  std::filesystem::remove(log);
}

std::string file_name(const std::string& s) {
  std::string out;
  bool changed = s.empty();
  for (const unsigned char c : s) {
    const bool ok = std::isalnum(c) || c == '_' || c == '-' || c == '.';
    out += ok ? char(c) : '_';
    changed |= !ok;
  }
  if (!out.empty() && out[0] == '.') out[0] = '_', changed = true;
  if (out.size() > 80) out.resize(80), changed = true;
  // a changed name keeps a hash of the original, so two names never share files
  if (changed) out += "-" + hex64(Hasher().add(s).value()).substr(0, 8);
  return out;
}

std::string text(const std::string& s) {
  std::string out;
  for (const unsigned char c : s) {
    if (c == '\'') out += "''";
    else if (c < 0x20 || c == 0x7f || c == '`') out += ' ';
    else out += char(c);
  }
  return out;
}

}  // namespace teleintent::plot
