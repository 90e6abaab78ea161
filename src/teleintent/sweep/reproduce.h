// One-command reproduction of the thesis (issue: every table with one
// command): simulate both scenarios, train every model, evaluate, run the
// feature-selection sweep, and write one REPORT.md that sets each regenerated
// table beside the thesis's numbers, with the command, wall time and peak
// memory of every stage, the claims of the thesis checked against the new
// numbers, and a manifest of the files the report must contain.
//
// Each stage is a normal `teleintent` command run as a child process (so the
// report's peak memory is that stage's own, from wait4) inside OUT/; a
// finished stage (OUT/stages/<stage>.json with rc 0, which names its output)
// is skipped when the command is rerun while its output is still there, so an
// interrupted reproduction resumes.
#pragma once
#include <map>
#include <string>
#include <vector>

namespace teleintent::sweep {

// How many of the profile's cores a stage uses. `one`: stages measured no
// faster on two threads than on one, with the same results (the Beta-LSTM and
// blended-MLP trainings, the target evaluations, the pick-and-place
// simulations, assistance; docs/reproduce.md); they run on one thread, two
// side by side. `all`: the grasp stages (convolutions, which scale) and the
// sweeps (their workers).
enum class Cores { one, all };

// The fixed pipeline; a profile only overrides keys of each stage's config.
struct Stage {
  std::string name;     // e.g. train_beta_lstm
  std::string command;  // simulate | train | eval | sweep
  std::string config;   // base config, relative to the repository root
  std::vector<std::string> set = {};  // the stage's own KEY=VALUE overrides; "{out}" stands for the profile's output folder
  std::vector<std::string> after = {};  // the earlier stages whose outputs (data files, run folders) it reads
  Cores cores = Cores::all;
  std::string mirror = {};  // a stage whose profile settings this one takes first (ablation and transfer stages)
  std::string style = {};   // transfer stages: the operator style left out of training
};
// Every stage, the transfer stages of all styles included.
const std::vector<Stage>& stages();
// The operator styles of the transfer (leave-one-style-out) stages:
// sim::operator_styles(), which a test keeps equal.
const std::vector<std::string>& transfer_styles();

struct Profile {
  std::string file, name, description, out;
  int threads = 2;  // cores; compute threads of every stage but the sweep and the one-core stages
  int jobs = 2;     // sweep workers (one thread each)
  bool side_by_side = true;  // one-core stages on one thread, as many at once as `threads` (false: one stage at a time)
  std::vector<std::string> shortened;                   // what the profile shortens compared with the thesis, and why
  std::vector<std::string> styles = transfer_styles();  // styles of the transfer table (profile key transfer_styles)
  std::string reference_lstm;  // JSON of scripts/reference_beta_lstm.py on this profile's data (profile key reference_lstm)
  std::map<std::string, std::vector<std::string>> set;  // stage -> KEY=VALUE overrides
};
// configs/reproduce/<name>.yaml for a profile name.
std::string profile_file(const std::string& name);
// The stages a profile runs: every stage but the transfer stages of styles
// it leaves out of `styles`.
std::vector<Stage> profile_stages(const Profile& p);
// A stage's command line (after the binary): its command, base config, the
// reproduction's settings, the stage's own and then the profile's `set`.
std::vector<std::string> stage_args(const Stage& st, const Profile& p);
// The profile `stages.NAME` entries whose settings a stage takes, in order:
// the stage it mirrors, all transfer stages of its kind (e.g.
// transfer_train_beta_lstm), then its own.
std::vector<std::string> stage_setting_names(const Stage& st);
// Parses a profile (errors name the file and key) and applies --set overrides
// (dotted keys of the profile file, e.g. stages.train_beta_lstm.train.epochs=3).
Profile load_profile(const std::string& path, const std::vector<std::string>& overrides);

struct StageResult {
  std::string stage, status;  // done | skipped (done before) | failed (rc N)
  std::string command, log, commit;  // commit the stage ran at
  int rc = 0;
  double seconds = 0, peak_rss_mb = 0;
  double started_s = -1;  // start, seconds after this run's first stage started; -1 when skipped
  // A skipped stage: the run that did it (when that run started, UTC) and its
  // start there; empty / -1 for records written before they were kept.
  std::string first_run;
  double first_started_s = -1;
};
// The wall time of the stages: from this run's first start to its last end,
// plus, for the skipped stages, the span of each earlier run that did them
// (its first such stage's start to its last one's end), and the seconds of
// those whose record has no start (as if they had run alone). With stages
// side by side it is less than the sum of their seconds.
double stages_wall_seconds(const std::vector<StageResult>& results);

// Runs the stages not yet done (all of them with `fresh`), then writes the
// report. Throws Error (exit 1) naming the stage and its log when one fails.
std::vector<StageResult> reproduce(const Profile& p, const std::string& binary, bool fresh);

// Problems of a report folder: files of its manifest.json that are missing or
// empty, and table cells (CSV) or report lines that hold NaN or inf. Empty = OK.
std::vector<std::string> check_report(const std::string& dir);

}  // namespace teleintent::sweep
