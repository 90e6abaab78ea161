// `teleintent import csv --spec SPEC.yaml INPUT... --out FILE.h5`: per-sample
// CSV recordings into HDF5 schema v1 (data/csv_import.h); `teleintent import
// rosbag --spec SPEC.yaml BAG... --out FILE.h5`: ROS 1 bags (ros/bag_import.h,
// in builds with ROS 1). Everything is read
// and validated before the output is written (atomically, under a temporary
// name), so a bad row leaves no file behind.
#include <spdlog/spdlog.h>

#include <filesystem>

#include "common.h"
#include "teleintent/data/csv_import.h"
#include "teleintent/data/h5_store.h"
#ifdef TELEINTENT_HAVE_ROS
#include "teleintent/ros/bag_import.h"
#endif

namespace teleintent::cli {

namespace {
struct ImportOptions {
  std::string spec;
  std::vector<std::string> inputs;
  std::string out;
  bool print_spec = false;
};

// --out naming one of the inputs (or the spec) would replace it with HDF5;
// an --out that cannot be made, or an input that cannot be read, is refused
// before any input is read (exit 4).
void refuse_input_as_output(const char* cmd, const ImportOptions& o) {
  for (const auto& in : o.inputs)
    if (const auto why = file_read_problem(in); !why.empty()) throw IoError(in + ": cannot be read: " + why);
  if (!o.out.empty()) check_output_creatable(o.out);  // a folder or device would be replaced
  std::vector<std::string> ins = o.inputs;
  ins.push_back(o.spec);
  for (const auto& in : ins) {
    std::error_code ec;
    if (std::filesystem::exists(o.out, ec) && std::filesystem::equivalent(in, o.out, ec))
      throw ConfigError(std::string(cmd) + ": --out " + o.out + " is the input " + in + "; write the HDF5 file elsewhere");
  }
}

// A spec error found while importing ("import csv: spec key 'episodes.x': ...")
// names the spec file, as those found when the spec is read do.
template <class F>
auto naming_spec(const std::string& spec_file, const std::string& command, F&& import) {
  try {
    return import();
  } catch (const ConfigError& e) {
    const std::string what = e.what(), prefix = command + ": ";
    if (what.rfind(prefix, 0) != 0) throw;
    throw ConfigError(spec_file + ": " + what.substr(prefix.size()));
  }
}

int run_import_csv(const ImportOptions& o) {
  logging::init("info");
  const auto spec = data::load_csv_spec(o.spec);
  if (o.print_spec) return std::fputs(config::to_yaml(spec).c_str(), stdout), 0;
  if (o.inputs.empty()) throw ConfigError("import csv: expected one or more CSV files after the options");
  if (o.out.empty()) throw ConfigError("import csv: --out FILE.h5 is required");
  refuse_input_as_output("import csv", o);
  const auto ds = naming_spec(o.spec, "import csv", [&] { return data::import_csv(spec, o.inputs); });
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

int run_import_rosbag(const ImportOptions& o) {
#ifdef TELEINTENT_HAVE_ROS
  logging::init("info");
  const auto spec = ros1::load_ros_spec(o.spec);
  if (o.print_spec) return std::fputs(config::to_yaml(spec).c_str(), stdout), 0;
  if (o.inputs.empty()) throw ConfigError("import rosbag: expected one or more bag files after the options");
  if (o.out.empty()) throw ConfigError("import rosbag: --out FILE.h5 is required");
  refuse_input_as_output("import rosbag", o);
  std::vector<ros1::BagImportStats> stats;
  const auto ds = naming_spec(o.spec, "import rosbag", [&] { return ros1::import_rosbag(spec, o.inputs, &stats); });
  data::write_dataset(o.out, ds);
  int64_t samples = 0, stale = 0, dup = 0, ref = 0;
  for (const auto& s : stats) samples += s.samples, stale += s.dropped_stale, dup += s.dropped_duplicate, ref += s.reference_messages;
  std::printf("imported        %zu episodes, %lld samples from %zu bag(s)\n", ds.episodes.size(), (long long)samples,
              o.inputs.size());
  std::printf("dropped         %lld of %lld %s messages: %lld stale (a field older than max_age %.3g s), %lld same time\n",
              (long long)(stale + dup), (long long)ref, spec.hand.position.topic.c_str(), (long long)stale, spec.max_age,
              (long long)dup);
  for (const auto& s : stats)
    if (s.dropped_stale > 0)
      std::printf("                %s: %lld stale, most for %s\n", s.episode.c_str(), (long long)s.dropped_stale,
                  s.stalest_field.c_str());
  std::printf("splits          train %zu, val %zu, test %zu\n", ds.splits.train.size(), ds.splits.val.size(),
              ds.splits.test.size());
  std::printf("wrote           %s\n", o.out.c_str());
  return 0;
#else
  throw ConfigError("import rosbag: this teleintent was built without ROS 1 (install the packages with scripts/setup.sh, "
                    "then rebuild; CMake prints 'ROS 1 support ON')");
#endif
}
}  // namespace

void register_import(CLI::App& app, Runner& run) {
  auto* cmd = app.add_subcommand("import", "convert recordings into HDF5 schema v1 (import csv | rosbag)");
  cmd->require_subcommand(1);
  auto* csv = cmd->add_subcommand("csv", "per-sample CSV logs -> schema v1 via a column-mapping spec (docs/import.md)");
  auto o = std::make_shared<ImportOptions>();
  csv->add_option("--spec", o->spec, "column-mapping spec (YAML; configs/import/csv_pick_place.yaml)")
      ->required()
      ->check(non_empty())->check(CLI::ExistingFile);
  // inputs are checked as they are read: a missing one is exit 4, as for every data file
  csv->add_option("inputs", o->inputs, "CSV files (one episode each, or many with an episode column)")->check(non_empty());
  csv->add_option("-o,--out", o->out, "output HDF5 file")->check(non_empty());
  csv->add_flag("--print-spec", o->print_spec, "print the resolved spec (every default filled in) and exit");
  csv->callback([&run, o] { run = [o] { return run_import_csv(*o); }; });

  auto* bag = cmd->add_subcommand("rosbag", "ROS 1 bags (one episode each) -> schema v1 via a topic spec (docs/import.md)");
  auto b = std::make_shared<ImportOptions>();
  bag->add_option("--spec", b->spec, "topic spec (YAML; configs/import/rosbag_pick_place.yaml)")
      ->required()
      ->check(non_empty())->check(CLI::ExistingFile);
  bag->add_option("inputs", b->inputs, "bag files, one episode each (named after the file)")->check(non_empty());
  bag->add_option("-o,--out", b->out, "output HDF5 file")->check(non_empty());
  bag->add_flag("--print-spec", b->print_spec, "print the resolved spec (every default filled in) and exit");
  bag->callback([&run, b] { run = [b] { return run_import_rosbag(*b); }; });
}

}  // namespace teleintent::cli
