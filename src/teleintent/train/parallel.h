// Data-parallel training on torch's c10d engine (ProcessGroupGloo over a
// TCPStore rendezvous), the same engine torch.distributed runs. One process
// per rank; rank 0's weights are broadcast, every rank trains on its slice of
// each global batch, and gradients are averaged with bucketed all-reduces.
//
// The rendezvous follows torchrun's environment (MASTER_ADDR, MASTER_PORT,
// WORLD_SIZE, RANK, LOCAL_RANK) or Slurm's (SLURM_PROCID, SLURM_NTASKS,
// SLURM_LOCALID, the first host of SLURM_NODELIST); `teleintent train
// --nproc N` sets the torchrun variables for N local ranks on loopback.
#pragma once
#include <torch/nn/module.h>
#include <torch/types.h>

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "teleintent/core/error.h"

namespace teleintent::train {

// A peer that died, never joined or timed out, or a port that is taken.
class DistributedError : public Error {
 public:
  explicit DistributedError(const std::string& what) : Error(what, 5) {}
};

struct ParallelOptions {
  std::string master_addr = "127.0.0.1";
  int port = 29500;
  int rank = 0, world = 1, local_rank = 0;
  double timeout_s = 300;  // rendezvous and every collective
  double bucket_mb = 25;   // gradient bucket size (as torch's DDP)
  std::string source;      // "torchrun", "slurm" or "" (single process)
  // Under torchrun's elastic agent (TORCHELASTIC_USE_AGENT_STORE=True) the
  // agent hosts the store: every rank connects as a client, under the prefix
  // /worker/attempt_<TORCHELASTIC_RESTART_COUNT>, as torch.distributed does.
  bool agent_store = false;
  int restart_count = 0;
};

// Reads the rendezvous from `env` (the process environment when empty is not
// wanted: pass environ_map()). torchrun's variables win over Slurm's. A
// variable that is present but malformed is a ConfigError naming it.
ParallelOptions parallel_from_env(const std::map<std::string, std::string>& env);
std::map<std::string, std::string> environ_map();
// MASTER_PORT from `env` (ConfigError when malformed), or `fallback` when unset.
int env_port(const std::map<std::string, std::string>& env, int fallback);
// "node[03-05,9],gpu1" -> "node03"; "a,b" -> "a"; "host" -> "host".
std::string first_slurm_host(const std::string& nodelist);

struct CommStats {
  double allreduce_seconds = 0;  // wall time inside gradient and metric all-reduces
  int64_t allreduce_calls = 0;
  int64_t allreduce_bytes = 0;
};

class DataParallel {
 public:
  // Rendezvous (blocks until all ranks joined or the timeout passed).
  explicit DataParallel(const ParallelOptions& o);
  ~DataParallel();
  DataParallel(const DataParallel&) = delete;
  DataParallel& operator=(const DataParallel&) = delete;

  int rank() const { return opt_.rank; }
  int world() const { return opt_.world; }
  bool is_main() const { return opt_.rank == 0; }
  const ParallelOptions& options() const { return opt_; }

  // Rank 0's parameters and buffers to every rank.
  void broadcast_module(torch::nn::Module& m);
  // grads <- sum_r(weight_r * grads_r) / sum_r(weight_r), in buckets of
  // bucket_mb; returns sum_r(weight_r) and sets `any_flag` to whether any
  // rank passed flag = true (one extra float in the last bucket each).
  double average_gradients(std::vector<torch::Tensor>& grads, double weight, bool flag, bool& any_flag);
  // Element-wise sum over ranks (float64).
  std::vector<double> sum(std::vector<double> v);
  void barrier();
  // Rank 0's `value` on every rank (through the store).
  std::string share_string(const std::string& key, const std::string& value);

  const CommStats& stats() const { return stats_; }

 private:
  struct Impl;
  ParallelOptions opt_;
  std::unique_ptr<Impl> impl_;
  CommStats stats_;
  std::vector<torch::Tensor> buckets_;
};

// This rank's contiguous slice [first, second) of n rows: rank r of W takes
// [r*n/W, (r+1)*n/W) (the slices cover [0, n) exactly once).
std::pair<int64_t, int64_t> shard_range(int64_t n, int rank, int world);

// `teleintent train --nproc N`: runs `argv` (the command without --nproc) as N
// local ranks on 127.0.0.1:port with one intra-op and one BLAS thread each.
// When a rank fails, the others get 2 x timeout + 5 s to exit before they are
// killed. Returns the first non-zero exit status (0 when all succeed).
int launch_local_ranks(const std::vector<std::string>& argv, int nproc, int port, double timeout_s);

}  // namespace teleintent::train
