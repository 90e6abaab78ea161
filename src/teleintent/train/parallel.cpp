#include "teleintent/train/parallel.h"

#include <c10/util/Exception.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <netinet/in.h>
#include <signal.h>
#include <spdlog/spdlog.h>
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/PrefixStore.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <thread>

#include "teleintent/core/signals.h"

extern char** environ;

namespace teleintent::train {

namespace {

std::string first_line(const std::string& s) {
  const auto nl = s.find('\n');
  return nl == std::string::npos ? s : s.substr(0, nl);
}

// c10::Error carries a backtrace after the message; keep the message's first line.
std::string message_of(const std::exception& e) {
  if (const auto* c = dynamic_cast<const c10::Error*>(&e)) return first_line(c->what_without_backtrace());
  return first_line(e.what());
}

int parse_int(const std::map<std::string, std::string>& env, const std::string& key, int lo, int hi) {
  const std::string& v = env.at(key);
  char* end = nullptr;
  errno = 0;
  const long x = std::strtol(v.c_str(), &end, 10);
  if (v.empty() || *end != '\0' || errno != 0 || x < lo || x > hi)
    throw ConfigError("environment variable " + key + ": expected an integer in [" + std::to_string(lo) + ", " +
                      std::to_string(hi) + "], got '" + v + "'");
  return static_cast<int>(x);
}

std::chrono::milliseconds to_ms(double s) { return std::chrono::milliseconds(static_cast<int64_t>(s * 1000)); }

}  // namespace

std::map<std::string, std::string> environ_map() {
  std::map<std::string, std::string> m;
  for (char** e = environ; e && *e; ++e) {
    const char* eq = std::strchr(*e, '=');
    if (eq) m.emplace(std::string(*e, static_cast<size_t>(eq - *e)), std::string(eq + 1));
  }
  return m;
}

int env_port(const std::map<std::string, std::string>& env, int fallback) {
  return env.count("MASTER_PORT") ? parse_int(env, "MASTER_PORT", 1, 65535) : fallback;
}

std::string first_slurm_host(const std::string& nodelist) {
  // The first entry of a comma list whose brackets may hold ranges: "n[03-05,9],m1".
  std::string first;
  int depth = 0;
  for (char c : nodelist) {
    if (c == '[') ++depth;
    if (c == ']') --depth;
    if (c == ',' && depth == 0) break;
    first += c;
  }
  // each bracket group stands for its first member: "rack[1-2]-n[05-06]" -> "rack1-n05"
  std::string host;
  for (size_t i = 0; i < first.size(); ++i) {
    if (first[i] != '[') {
      host += first[i];
      continue;
    }
    const size_t close = first.find(']', i);
    std::string inner = first.substr(i + 1, close == std::string::npos ? std::string::npos : close - i - 1);
    host += inner.substr(0, inner.find_first_of(",-"));
    if (close == std::string::npos) break;
    i = close;
  }
  return host;
}

ParallelOptions parallel_from_env(const std::map<std::string, std::string>& env) {
  ParallelOptions o;
  auto has = [&](const char* k) { return env.count(k) > 0; };
  if (has("WORLD_SIZE") || has("RANK")) {
    for (const char* k : {"WORLD_SIZE", "RANK"})
      if (!has(k)) throw ConfigError(std::string("environment variable ") + k + ": missing (torchrun sets WORLD_SIZE and RANK together)");
    o.source = "torchrun";
    o.world = parse_int(env, "WORLD_SIZE", 1, 65536);
    o.rank = parse_int(env, "RANK", 0, o.world - 1);
    o.local_rank = has("LOCAL_RANK") ? parse_int(env, "LOCAL_RANK", 0, 65535) : o.rank;
    if (has("MASTER_ADDR")) o.master_addr = env.at("MASTER_ADDR");
    o.port = env_port(env, o.port);
    o.agent_store = has("TORCHELASTIC_USE_AGENT_STORE") && env.at("TORCHELASTIC_USE_AGENT_STORE") == "True";
    if (has("TORCHELASTIC_RESTART_COUNT")) o.restart_count = parse_int(env, "TORCHELASTIC_RESTART_COUNT", 0, 1 << 30);
  } else if (has("SLURM_PROCID") && has("SLURM_NTASKS")) {
    o.source = "slurm";
    o.world = parse_int(env, "SLURM_NTASKS", 1, 65536);
    o.rank = parse_int(env, "SLURM_PROCID", 0, o.world - 1);
    o.local_rank = has("SLURM_LOCALID") ? parse_int(env, "SLURM_LOCALID", 0, 65535) : 0;
    if (has("MASTER_ADDR"))
      o.master_addr = env.at("MASTER_ADDR");
    else if (has("SLURM_NODELIST") || has("SLURM_JOB_NODELIST"))
      o.master_addr = first_slurm_host(has("SLURM_NODELIST") ? env.at("SLURM_NODELIST") : env.at("SLURM_JOB_NODELIST"));
    o.port = env_port(env, o.port);
  }
  if (o.master_addr.empty()) throw ConfigError("environment variable MASTER_ADDR: expected a host name or address, got ''");
  return o;
}

std::pair<int64_t, int64_t> shard_range(int64_t n, int rank, int world) {
  return {n * rank / world, n * (rank + 1) / world};
}

namespace {
// Waits for one collective; a dead or silent peer becomes a DistributedError naming the rank.
void wait_for(const ParallelOptions& o, const char* what, c10::intrusive_ptr<c10d::Work>& work) {
  try {
    work->wait(to_ms(o.timeout_s));
  } catch (const std::exception& e) {
    throw DistributedError("rank " + std::to_string(o.rank) + "/" + std::to_string(o.world) + ": " + what +
                           " failed (a peer rank died, or did not answer within " +
                           std::to_string(static_cast<int>(o.timeout_s)) + " s): " + message_of(e));
  }
}
}  // namespace

struct DataParallel::Impl {
  c10::intrusive_ptr<c10d::Store> store;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> pg;
};

DataParallel::DataParallel(const ParallelOptions& o) : opt_(o), impl_(std::make_unique<Impl>()) {
  const std::string where = o.master_addr + ":" + std::to_string(o.port);
  const std::string me = "rank " + std::to_string(o.rank) + "/" + std::to_string(o.world);
  c10d::TCPStoreOptions so;
  so.port = static_cast<uint16_t>(o.port);
  so.isServer = o.rank == 0 && !o.agent_store;
  so.numWorkers = static_cast<size_t>(o.world);
  so.waitWorkers = !o.agent_store;
  so.timeout = to_ms(o.timeout_s);
  try {
    impl_->store = c10::make_intrusive<c10d::TCPStore>(o.master_addr, so);
    if (o.agent_store)
      impl_->store = c10::make_intrusive<c10d::PrefixStore>("/worker/attempt_" + std::to_string(o.restart_count), impl_->store);
  } catch (const std::exception& e) {
    const std::string m = message_of(e);
    if (m.find("already in use") != std::string::npos || m.find("errno: 98") != std::string::npos)
      throw DistributedError(me + ": port " + std::to_string(o.port) + " on " + o.master_addr +
                             " is already in use (another run or process holds it); choose another with --master-port or MASTER_PORT");
    if (o.rank == 0)
      throw DistributedError(me + ": rendezvous at " + where + ": not all " + std::to_string(o.world) + " ranks joined within " +
                             std::to_string(static_cast<int>(o.timeout_s)) + " s (" + m + ")");
    throw DistributedError(me + ": cannot reach the rendezvous at " + where + " within " +
                           std::to_string(static_cast<int>(o.timeout_s)) + " s (" + m + ")");
  }
  try {
    auto go = c10d::ProcessGroupGloo::Options::create(to_ms(o.timeout_s));
    const char* ifname = std::getenv("GLOO_SOCKET_IFNAME");
    if (ifname && *ifname)
      go->devices.push_back(c10d::ProcessGroupGloo::createDeviceForInterface(ifname));
    else if (o.master_addr == "127.0.0.1" || o.master_addr == "localhost")
      go->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1"));
    else
      go->devices.push_back(c10d::ProcessGroupGloo::createDefaultDevice());
    go->threads = 1;
    impl_->pg = c10::make_intrusive<c10d::ProcessGroupGloo>(impl_->store, o.rank, o.world, go);
  } catch (const std::exception& e) {
    const std::string m = message_of(e);
    if (m.find("imeout") != std::string::npos)
      throw DistributedError(me + ": Gloo process group at " + where + ": not all " + std::to_string(o.world) +
                             " ranks joined within " + std::to_string(static_cast<int>(o.timeout_s)) + " s (" + m + ")");
    throw DistributedError(me + ": Gloo process group at " + where + " failed: " + m);
  }
}

DataParallel::~DataParallel() = default;

void DataParallel::broadcast_module(torch::nn::Module& m) {
  torch::NoGradGuard ng;
  std::vector<torch::Tensor> ts;
  for (auto& p : m.parameters()) ts.push_back(p);
  for (auto& b : m.buffers()) ts.push_back(b);
  if (ts.empty()) return;
  std::vector<torch::Tensor> flat;
  for (auto& t : ts) flat.push_back(t.detach().reshape(-1).to(torch::kFloat32));
  std::vector<torch::Tensor> one{torch::cat(flat)};
  c10d::BroadcastOptions bo;
  bo.rootRank = 0;
  auto w = impl_->pg->broadcast(one, bo);
  wait_for(opt_, "broadcast of the initial weights", w);
  int64_t off = 0;
  for (auto& t : ts) {
    const int64_t n = t.numel();
    t.copy_(one[0].narrow(0, off, n).view(t.sizes()));
    off += n;
  }
}

double DataParallel::average_gradients(std::vector<torch::Tensor>& grads, double weight, bool flag, bool& any_flag) {
  torch::NoGradGuard ng;
  const auto t0 = std::chrono::steady_clock::now();
  // Buckets: consecutive gradients up to bucket_mb each; the last one carries
  // (weight, flag) in its two extra floats. Allocated once per layout.
  const int64_t cap = std::max<int64_t>(1, static_cast<int64_t>(opt_.bucket_mb * (1 << 20) / 4));
  std::vector<std::pair<size_t, size_t>> spans;  // [first grad, end grad) per bucket
  std::vector<int64_t> sizes;
  size_t first = 0;
  int64_t acc = 0;
  for (size_t i = 0; i < grads.size(); ++i) {
    acc += grads[i].numel();
    if (acc >= cap || i + 1 == grads.size()) {
      spans.emplace_back(first, i + 1);
      sizes.push_back(acc);
      first = i + 1;
      acc = 0;
    }
  }
  if (spans.empty()) spans.emplace_back(0, 0), sizes.push_back(0);
  sizes.back() += 2;
  bool same = buckets_.size() == sizes.size();
  for (size_t b = 0; same && b < sizes.size(); ++b) same = buckets_[b].numel() == sizes[b];
  if (!same) {
    buckets_.clear();
    for (int64_t s : sizes) buckets_.push_back(torch::empty({s}, torch::kFloat32));
  }
  const float w = static_cast<float>(weight);
  for (size_t b = 0; b < spans.size(); ++b) {
    int64_t off = 0;
    for (size_t i = spans[b].first; i < spans[b].second; ++i) {
      const int64_t n = grads[i].numel();
      auto dst = buckets_[b].narrow(0, off, n);
      torch::mul_out(dst, grads[i].reshape(-1), w);
      off += n;
    }
  }
  float* tail = buckets_.back().data_ptr<float>() + buckets_.back().numel() - 2;
  tail[0] = w;
  tail[1] = flag ? 1.f : 0.f;
  std::vector<c10::intrusive_ptr<c10d::Work>> works;
  for (auto& bucket : buckets_) {
    std::vector<torch::Tensor> one{bucket};
    works.push_back(impl_->pg->allreduce(one));
    stats_.allreduce_bytes += bucket.numel() * 4;
  }
  for (auto& wk : works) wait_for(opt_, "gradient all-reduce", wk);
  const double total = tail[0];
  any_flag = tail[1] > 0.5f;
  if (total > 0) {
    for (size_t b = 0; b < spans.size(); ++b) {
      int64_t off = 0;
      for (size_t i = spans[b].first; i < spans[b].second; ++i) {
        const int64_t n = grads[i].numel();
        torch::div_out(grads[i], buckets_[b].narrow(0, off, n).view(grads[i].sizes()), total);
        off += n;
      }
    }
  }
  stats_.allreduce_calls += static_cast<int64_t>(buckets_.size());
  stats_.allreduce_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return total;
}

std::vector<double> DataParallel::sum(std::vector<double> v) {
  if (v.empty()) return v;
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<torch::Tensor> one{torch::from_blob(v.data(), {static_cast<int64_t>(v.size())}, torch::kFloat64).clone()};
  auto w = impl_->pg->allreduce(one);
  wait_for(opt_, "metric all-reduce", w);
  std::copy_n(one[0].data_ptr<double>(), v.size(), v.begin());
  stats_.allreduce_calls += 1;
  stats_.allreduce_bytes += static_cast<int64_t>(v.size() * 8);
  stats_.allreduce_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return v;
}

void DataParallel::barrier() {
  auto w = impl_->pg->barrier();
  wait_for(opt_, "barrier", w);
}

std::string DataParallel::share_string(const std::string& key, const std::string& value) {
  try {
    if (is_main()) {
      impl_->store->set(key, std::vector<uint8_t>(value.begin(), value.end()));
      return value;
    }
    const auto v = impl_->store->get(key);
    return std::string(v.begin(), v.end());
  } catch (const std::exception& e) {
    throw DistributedError("rank " + std::to_string(opt_.rank) + "/" + std::to_string(opt_.world) + ": store key '" + key +
                           "' not shared by rank 0 within " + std::to_string(static_cast<int>(opt_.timeout_s)) +
                           " s: " + message_of(e));
  }
}

int launch_local_ranks(const std::vector<std::string>& argv, int nproc, int port, double timeout_s) {
  if (port == 0) {
    // A free ephemeral port (released again; the rendezvous binds it a moment later).
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof a;
    if (fd < 0 || ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 ||
        ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) != 0)
      throw DistributedError(std::string("--nproc: cannot find a free port on 127.0.0.1: ") + std::strerror(errno));
    port = ntohs(a.sin_port);
    ::close(fd);
  }
  // Environment and argv are built before fork: the child only calls execve.
  std::vector<std::string> base;
  static const char* drop[] = {"RANK=", "LOCAL_RANK=", "WORLD_SIZE=", "MASTER_ADDR=", "MASTER_PORT=",
                               "OMP_NUM_THREADS=", "OPENBLAS_NUM_THREADS=", "TELEINTENT_RANK_THREADS="};
  for (char** e = environ; e && *e; ++e) {
    bool skip = false;
    for (const char* d : drop) skip |= std::strncmp(*e, d, std::strlen(d)) == 0;
    if (!skip) base.emplace_back(*e);
  }
  for (const char* v : {"MASTER_ADDR=127.0.0.1", "OMP_NUM_THREADS=1", "OPENBLAS_NUM_THREADS=1", "TELEINTENT_RANK_THREADS=1"})
    base.emplace_back(v);
  base.push_back("MASTER_PORT=" + std::to_string(port));
  base.push_back("WORLD_SIZE=" + std::to_string(nproc));
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  std::vector<std::vector<std::string>> envs(nproc, base);
  std::vector<std::vector<char*>> envp(nproc);
  for (int r = 0; r < nproc; ++r) {
    envs[r].push_back("RANK=" + std::to_string(r));
    envs[r].push_back("LOCAL_RANK=" + std::to_string(r));
    for (auto& s : envs[r]) envp[r].push_back(const_cast<char*>(s.c_str()));
    envp[r].push_back(nullptr);
  }
  std::fflush(nullptr);
  std::vector<pid_t> pids(nproc, -1);
  for (int r = 0; r < nproc; ++r) {
    const pid_t pid = ::fork();
    if (pid < 0) throw DistributedError(std::string("--nproc: fork failed: ") + std::strerror(errno));
    if (pid == 0) {
      ::prctl(PR_SET_PDEATHSIG, SIGKILL);  // a killed launcher takes its ranks with it
      ::execve("/proc/self/exe", args.data(), envp[r].data());
      ::_exit(127);
    }
    pids[r] = pid;
    register_child(pid);  // SIGINT / SIGTERM reach the ranks, which clean up their own temporary files
  }
  std::fprintf(stderr, "launched %d ranks on 127.0.0.1:%d (1 intra-op and 1 BLAS thread each)\n", nproc, port);
  int first_rc = 0, running = nproc;
  std::vector<int> rcs(nproc, -1);
  bool deadline_set = false;
  auto deadline = std::chrono::steady_clock::now();
  while (running > 0) {
    int status = 0;
    const pid_t pid = ::waitpid(-1, &status, WNOHANG);
    if (pid > 0) {
      unregister_child(pid);
      for (int r = 0; r < nproc; ++r) {
        if (pids[r] != pid) continue;
        rcs[r] = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
        --running;
        if (rcs[r] != 0) {
          std::fprintf(stderr, "rank %d exited with status %d%s\n", r, rcs[r],
                       WIFSIGNALED(status) ? (std::string(" (signal ") + strsignal(WTERMSIG(status)) + ")").c_str() : "");
          if (first_rc == 0) first_rc = rcs[r];
          if (!deadline_set) {
            deadline_set = true;
            deadline = std::chrono::steady_clock::now() + to_ms(2 * timeout_s + 5);
          }
        }
      }
      continue;
    }
    if (pid < 0 && errno != EINTR) break;
    if (deadline_set && std::chrono::steady_clock::now() > deadline) {
      for (int r = 0; r < nproc; ++r)
        if (rcs[r] < 0) {
          std::fprintf(stderr, "rank %d did not exit within 2 x timeout + 5 s after a failed rank; killing it\n", r);
          ::kill(pids[r], SIGKILL);
        }
      deadline = std::chrono::steady_clock::time_point::max();  // killed once; now only reap
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return first_rc;
}

}  // namespace teleintent::train
