#include "teleintent/runs/model_kinds.h"

#include <filesystem>

#include "teleintent/core/error.h"
#include "teleintent/core/run_dir.h"
#include "teleintent/models/beta_gru.h"
#include "teleintent/models/beta_lstm.h"
#include "teleintent/runs/beta_seq_run.h"

namespace fs = std::filesystem;

namespace teleintent::runs {

namespace {

// A sequence network whose options take the shared model section (hidden, dense1, dense2, dropout).
template <class Impl, class Options>
models::BetaSequence sequence(const BetaSeqModelConfig& m, int64_t input) {
  return std::make_shared<Impl>(Options(input).hidden(m.hidden).dense1(m.dense1).dense2(m.dense2).dropout(m.dropout));
}

models::BetaSequence beta_lstm(const BetaSeqModelConfig& m, int64_t input) {
  return std::make_shared<models::BetaLstmImpl>(models::BetaLstmOptions(input)
                                                    .hidden(m.hidden)
                                                    .dense1(m.dense1)
                                                    .dense2(m.dense2)
                                                    .dropout(m.dropout)
                                                    .fused(m.fused_lstm));
}

using T = ModelTask;
// The registry: one line per kind.
const std::vector<ModelKind> kModelKinds = {
    {"beta_lstm", T::kTargetSequence, "LSTM model", "Beta-LSTM, thesis Fig. 3.4", beta_lstm, true},
    {"beta_gru", T::kTargetSequence, "GRU model", "Beta-GRU: the Beta-LSTM's head over a GRU",
     sequence<models::BetaGruImpl, models::BetaGruOptions>},
    {"blended_mlp", T::kTargetBlend, "Blended model", "blended MLP over a sequence run and the baseline, Fig. 3.5", {}, true},
    {"conv_bilstm_ae", T::kGraspEncoder, "Autoencoder", "CNN-BiLSTM depth autoencoder, Fig. 3.7", {}, true},
    {"lstm_mdn", T::kGraspMdn, "LSTM-MDN", "point-of-grasp mixture density network, Fig. 3.8", {}, true},
};

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : "|") + x;
  return s;
}

}  // namespace

const char* task_name(ModelTask task) {
  switch (task) {
    case T::kTargetSequence: return "target sequence model";
    case T::kTargetBlend: return "blended target model";
    case T::kGraspEncoder: return "grasp autoencoder";
    case T::kGraspMdn: return "grasp mixture density network";
  }
  return "";
}

const std::vector<ModelKind>& model_kinds() { return kModelKinds; }

std::vector<std::string> model_kind_names(ModelTask task) {
  std::vector<std::string> v;
  for (const auto& k : kModelKinds)
    if (k.task == task) v.push_back(k.name);
  return v;
}

std::vector<std::string> model_kind_names() {
  std::vector<std::string> v;
  for (const auto& k : kModelKinds) v.push_back(k.name);
  return v;
}

std::string kind_list(ModelTask task) { return join(model_kind_names(task)); }
std::string kind_list() { return join(model_kind_names()); }

const ModelKind* lookup_model_kind(const std::string& name) {
  for (const auto& k : kModelKinds)
    if (k.name == name) return &k;
  return nullptr;
}

const ModelKind& find_model_kind(const std::string& name, const std::string& where) {
  if (const ModelKind* k = lookup_model_kind(name)) return *k;
  throw ConfigError(where + ": expected one of " + kind_list() + ", got '" + name + "'");
}

const ModelKind& run_kind(const std::string& dir, ModelTask task) {
  std::error_code ec;
  if (fs::is_regular_file(dir, ec)) throw ConfigError(dir + ": a file, expected a run folder");
  if (!fs::is_directory(dir, ec)) throw ConfigError(dir + ": no such run folder");
  if (!fs::is_regular_file(dir + "/config.yaml", ec))
    throw ConfigError(dir + "/config.yaml: missing or not a file (is " + dir + " a run folder?)");
  const std::string name = run_model_kind(dir);
  for (const auto& k : kModelKinds)
    if (k.name == name && k.task == task) return k;
  throw ConfigError(dir + ": holds a '" + (name.empty() ? std::string("unknown") : name) + "' run, expected a " +
                    task_name(task) + " (" + kind_list(task) + ")");
}

}  // namespace teleintent::runs
