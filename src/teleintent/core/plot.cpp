#include "teleintent/core/plot.h"

#include <cstdlib>
#include <filesystem>

#include "teleintent/core/error.h"

namespace teleintent::plot {

bool gnuplot_available() { return std::system("command -v gnuplot >/dev/null 2>&1") == 0; }

void render(const std::string& dir, const std::string& name, const std::string& script) {
  const std::string gp = (std::filesystem::path(dir) / (name + ".gp")).string();
  write_file_atomic(gp, script);
  if (!gnuplot_available()) throw IoError("gnuplot not found (install gnuplot-nox): cannot render " + gp);
  const std::string cmd = "cd '" + dir + "' && gnuplot '" + name + ".gp' 2>'" + name + ".gp.log'";
  if (std::system(cmd.c_str()) != 0)
    throw IoError(gp + ": gnuplot failed (see " + name + ".gp.log)");
  std::filesystem::remove(std::filesystem::path(dir) / (name + ".gp.log"));
}

}  // namespace teleintent::plot
