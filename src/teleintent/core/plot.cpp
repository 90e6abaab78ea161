#include "teleintent/core/plot.h"

#include <unistd.h>

#include <cctype>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>

#include "teleintent/core/error.h"
#include "teleintent/core/hash.h"
#include "teleintent/core/process.h"
#include "teleintent/core/signals.h"

namespace teleintent::plot {

bool gnuplot_available() { return program_available("gnuplot"); }

namespace {
// gnuplot's error lines name the script it ran, the temporary copy: the log
// is rewritten to name the kept script, whose lines they are. Best effort:
// otherwise the log stays as gnuplot left it.
void name_kept_script(const std::string& log, const std::string& ran, const std::string& kept) {
  std::ifstream in(log);
  std::string body((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  for (size_t at = 0; (at = body.find(ran, at)) != std::string::npos; at += kept.size()) body.replace(at, ran.size(), kept);
  try {
    write_file_atomic(log, body);
  } catch (const IoError&) {
  }
}
}  // namespace

void render(const std::string& dir, const std::string& name, const std::string& script) {
  const std::filesystem::path d(dir);
  const std::string gp = (d / (name + ".gp")).string();
  const std::string log = gp + ".log";
  // gnuplot writes a temporary PNG, renamed into place once it has exited
  // well: a full disk or a signal never leaves a truncated NAME.png. The kept
  // NAME.gp names NAME.png, so a user's `gnuplot NAME.gp` re-renders it; the
  // copy gnuplot runs names the temporary.
  if (name.empty() || name != text(name) || name.find('/') != std::string::npos)  // callers pass file_name()s
    throw std::logic_error("plot::render: '" + name + "' is not a plain file name");
  const std::string output = "set output '" + name + ".png'";
  const size_t at = script.find(output);
  if (at == std::string::npos) throw std::logic_error("plot::render: the script of " + gp + " does not " + output);
  const std::string tag = temp_suffix();
  const std::string png_tmp = "." + name + ".png" + tag, run_gp = "." + name + ".gp" + tag;
  const TempFileGuard png_guard((d / png_tmp).string()), gp_guard((d / run_gp).string());
  write_file_atomic(gp, script);
  if (!gnuplot_available()) throw IoError("gnuplot not found (install gnuplot-nox): cannot render " + gp);
  write_file_synced((d / run_gp).string(), std::string(script).replace(at, output.size(), "set output '" + png_tmp + "'"),
                    gp);
  ProcessOptions o;
  o.cwd = dir;
  o.stderr_path = log;
  const int status = run_process({"gnuplot", run_gp}, o).status;
  std::error_code ec;
  std::filesystem::remove(d / run_gp, ec);
  const auto fail = [&](const std::string& why) {
    std::filesystem::remove(d / png_tmp, ec);
    throw IoError(gp + ": " + why);
  };
  if (status != 0) {
    name_kept_script(log, run_gp, name + ".gp");
    fail("gnuplot failed (see " + log + ")");
  }
  if (!std::filesystem::is_regular_file(d / png_tmp, ec) || std::filesystem::file_size(d / png_tmp, ec) == 0)
    fail("gnuplot wrote no image (see " + log + ")");
  try {
    fsync_file((d / png_tmp).string(), (d / (name + ".png")).string());
  } catch (const IoError&) {
    std::filesystem::remove(d / png_tmp, ec);
    throw;
  }
  std::filesystem::rename(d / png_tmp, d / (name + ".png"), ec);
  if (ec) fail("cannot move " + name + ".png into place: " + ec.message());
  std::filesystem::remove(log, ec);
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
