// The trainer's resolved config (train.* keys): part of every run's config,
// so runs/ can resolve a saved run without the trainer itself.
#pragma once
#include <cstdint>
#include <string>

namespace teleintent::runs {

struct TrainerConfig {
  int64_t epochs = 300;
  int64_t batch_size = 512;
  double lr = 1e-3;
  double weight_decay = 0.0;
  std::string schedule = "plateau";
  double lr_factor = 0.5;
  int64_t lr_patience = 8;
  double min_lr = 1e-5;
  int64_t patience = 25;
  double grad_clip = 1.0;
  std::string device = "auto";

  template <class V>
  void visit(V& v) {
    v("epochs", epochs, 1, 100000, "maximum epochs (thesis Table 4.2: 279 for the LSTM)");
    v("batch_size", batch_size, 1, 1 << 20, "batch size (thesis: 512)");
    v("lr", lr, 1e-7, 1.0, "Adam learning rate");
    v("weight_decay", weight_decay, 0.0, 1.0, "Adam weight decay");
    v.choice("schedule", schedule, {"none", "plateau", "cosine"},
             "learning-rate schedule: none, plateau (x lr_factor after lr_patience epochs without improvement), cosine");
    v("lr_factor", lr_factor, 0.01, 1.0, "plateau: factor per reduction");
    v("lr_patience", lr_patience, 1, 10000, "plateau: epochs without improvement before a reduction");
    v("min_lr", min_lr, 0.0, 1.0, "lower bound of the learning rate");
    v.require(min_lr <= lr, "min_lr", "at most train.lr (" + std::to_string(lr) + ")");
    v("patience", patience, 1, 100000, "early stopping: epochs without validation improvement");
    v("grad_clip", grad_clip, 0.0, 1e6, "clip the gradient norm to this (0 = off)");
    v.choice("device", device, {"auto", "cpu", "cuda"}, "auto = cuda when this libtorch has it, else cpu");
  }
};

}  // namespace teleintent::runs
