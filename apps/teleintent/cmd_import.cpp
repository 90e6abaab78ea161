// `teleintent import csv --spec SPEC.yaml INPUT... --out FILE.h5`: per-sample
// CSV recordings into HDF5 schema v1 (data/csv_import.h). Everything is read
// and validated before the output is written (atomically, under a temporary
// name), so a bad row leaves no file behind.
#include <spdlog/spdlog.h>

#include "common.h"
#include "teleintent/data/csv_import.h"
#include "teleintent/data/h5_store.h"

namespace teleintent::cli {

namespace {
struct ImportCsvOptions {
  std::string spec;
  std::vector<std::string> inputs;
  std::string out;
  bool print_spec = false;
};

int run_import_csv(const ImportCsvOptions& o) {
  logging::init("info");
  const auto spec = data::load_csv_spec(o.spec);
  if (o.print_spec) return std::fputs(config::to_yaml(spec).c_str(), stdout), 0;
  if (o.inputs.empty()) throw ConfigError("import csv: expected one or more CSV files after the options");
  if (o.out.empty()) throw ConfigError("import csv: --out FILE.h5 is required");
  const auto ds = data::import_csv(spec, o.inputs);
  data::write_dataset(o.out, ds);
  int64_t samples = 0;
  for (const auto& e : ds.episodes) samples += e.num_samples();
  std::printf("imported        %zu episodes, %lld samples from %zu CSV file(s)\n", ds.episodes.size(), (long long)samples,
              o.inputs.size());
  std::printf("splits          train %zu, val %zu, test %zu\n", ds.splits.train.size(), ds.splits.val.size(),
              ds.splits.test.size());
  std::printf("wrote           %s\n", o.out.c_str());
  return 0;
}
}  // namespace

void register_import(CLI::App& app, Runner& run) {
  auto* cmd = app.add_subcommand("import", "convert recordings into HDF5 schema v1 (import csv)");
  cmd->require_subcommand(1);
  auto* csv = cmd->add_subcommand("csv", "per-sample CSV logs -> schema v1 via a column-mapping spec (docs/import.md)");
  auto o = std::make_shared<ImportCsvOptions>();
  csv->add_option("--spec", o->spec, "column-mapping spec (YAML; configs/import/csv_pick_place.yaml)")
      ->required()
      ->check(CLI::ExistingFile);
  csv->add_option("inputs", o->inputs, "CSV files (one episode each, or many with an episode column)")
      ->check(CLI::ExistingFile);
  csv->add_option("-o,--out", o->out, "output HDF5 file");
  csv->add_flag("--print-spec", o->print_spec, "print the resolved spec (every default filled in) and exit");
  csv->callback([&run, o] { run = [o] { return run_import_csv(*o); }; });
}

}  // namespace teleintent::cli
