// Config-driven sweeps (issue: ablations without code): a base config plus
// axes over dotted keys (grid axes multiply; an explicit list of points
// multiplies with them), each point a normal run folder of `teleintent train`,
// results collected into one table. Points run as worker processes (`jobs`,
// each pinned to one BLAS thread), or in shards for a cluster scheduler
// (index % N == i); finished points (scores.json present) are skipped, an
// interrupted one is resumed, a failed one is reported without stopping the rest.
#pragma once
#include <sys/types.h>

#include <string>
#include <vector>

namespace YAML {
class Node;
}

namespace teleintent::sweep {

struct Point {
  int index = 0;
  std::string label;                   // e.g. "lookback=7"
  std::vector<std::string> overrides;  // KEY=VALUE
  std::string dir() const;             // points/p<index>-<label>
};

struct Spec {
  std::string file, name, command = "train", base, out;
  std::vector<std::string> set;   // overrides for every point
  std::vector<Point> points;      // expanded
  std::vector<std::string> metrics;
  std::vector<std::pair<std::string, std::string>> reference;  // label -> thesis value
  std::string reference_title = "Thesis";
};

// Parses a sweep file (errors name the file and key) and applies --set overrides to it.
Spec load(const std::string& path, const std::vector<std::string>& overrides);

// The `out` folder of a sweep or reproduction: empty, "." or the root (after
// normalisation) would spread its folders over the working folder or the
// file system (and `reproduce --fresh` removes its subfolders there).
bool usable_out_folder(const std::string& out);

struct Shard {
  int index = 0, count = 1;
};
Shard parse_shard(const std::string& s);  // "i/N"

struct PointResult {
  Point point;
  std::string status;  // done | skipped (already done) | failed (rc N) | missing
  std::vector<std::pair<std::string, double>> values;  // from scores.json
  double seconds = 0;
};

// Runs this shard's points with `jobs` workers; returns their results.
std::vector<PointResult> run(const Spec& spec, int jobs, Shard shard, const std::string& binary);
// Reads every point's scores.json and writes OUT/results.{md,csv,json}; returns the results.
// only_merge (`sweep --collect`): refuse (ConfigError, nothing written)
// when no point of these settings is done and the sweep evidently ran with
// others (a point stale, or no point with a folder).
std::vector<PointResult> collect(const Spec& spec, bool only_merge = false);

// {a.b: 1, c: {d: 2}} -> ["a.b=1", "c.d=2"]: nested mappings flatten to dotted
// keys, lists stay values (flow YAML). Empty for a missing or non-map node.
std::vector<std::string> flatten_overrides(const YAML::Node& n, const std::string& prefix = "");

// Starts `binary args...` with stdout and stderr appended to `log` and stdin
// from /dev/null; `one_thread` pins it to one BLAS / OpenMP thread. Throws
// IoError when it cannot start.
pid_t spawn_process(const std::string& binary, const std::vector<std::string>& args, const std::string& log,
                    bool one_thread);

}  // namespace teleintent::sweep
