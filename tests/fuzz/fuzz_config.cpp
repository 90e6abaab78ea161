// The config layer: a YAML file plus `--set` overrides, resolved into the
// simulate command's config (sim/simulate_config.h, both scenarios) as
// `simulate --config F --set ...` does, and printed back.
// Input: the file's text; lines "--set KEY=VALUE" are taken out as overrides.
#include <sstream>

#include "fuzz_util.h"
#include "teleintent/core/config.h"
#include "teleintent/sim/simulate_config.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string file, line;
  std::vector<std::string> sets;
  std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
  while (std::getline(in, line)) {
    if (line.rfind("--set ", 0) == 0) sets.push_back(line.substr(6));
    else file += line + "\n";
  }
  const std::string path = teleintent::fuzz::as_file(reinterpret_cast<const uint8_t*>(file.data()), file.size(), ".yaml");
  teleintent::fuzz::expect_clean([&] {
    const auto c = teleintent::config::load<teleintent::sim::SimulateConfig>(path, sets);
    (void)teleintent::config::to_yaml(c);  // the resolved config prints (what every run folder saves)
  });
  return 0;
}
