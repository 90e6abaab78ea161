// The registry of model kinds: each trainable model's name (the config key
// model.kind), the task it serves, its label in tables and, for the target
// task's sequence models, how its network is built from the run's model
// section. train, eval, predict, bench, reproduce and the ROS node consult this
// one list; commands dispatch on a kind's task, never on its name.
//
// Adding a kind (docs/development.md, "Adding a model kind"): its module's own
// files (models/) plus one line in kModelKinds (model_kinds.cpp).
#pragma once
#include <functional>
#include <string>
#include <vector>

#include "teleintent/models/beta_sequence.h"

namespace teleintent::runs {

struct BetaSeqModelConfig;

// What a run of the kind is, and so which loader, trainer and evaluator take it.
enum class ModelTask {
  kTargetSequence,  // per-step Beta over the object line (runs/beta_seq_run.h)
  kTargetBlend,     // blended object classifier over a sequence run (runs/blended_run.h)
  kGraspEncoder,    // depth-frame autoencoder (runs/autoencoder_run.h)
  kGraspMdn,        // point-of-grasp mixture density network (runs/mdn_run.h)
};
const char* task_name(ModelTask task);

struct ModelKind {
  std::string name;   // model.kind
  ModelTask task;
  std::string label;  // row label in evaluation tables
  std::string summary;
  // Target sequence kinds: the network for `input` features, from the run's model section.
  std::function<models::BetaSequence(const BetaSeqModelConfig&, int64_t input)> build_sequence;
  // Whether runtime/ has an allocation-free fused forward for it (else --backend libtorch).
  bool fused_runtime = false;
};

const std::vector<ModelKind>& model_kinds();
// The kinds of one task, in registry order.
std::vector<std::string> model_kind_names(ModelTask task);
std::vector<std::string> model_kind_names();
// "a|b|c" of the names above.
std::string kind_list(ModelTask task);
std::string kind_list();
// The kind called `name`, or null.
const ModelKind* lookup_model_kind(const std::string& name);
// The kind called `name`; a ConfigError naming `where` (e.g. "config key 'model.kind'") otherwise.
const ModelKind& find_model_kind(const std::string& name, const std::string& where);
// The kind of the run in `dir` (its config.yaml's model.kind), which must serve `task`;
// a ConfigError naming the folder and the kinds expected otherwise.
const ModelKind& run_kind(const std::string& dir, ModelTask task);

}  // namespace teleintent::runs
