// Helpers shared by the tests: temporary folders, running the CLI, free
// ports and background processes.
#pragma once
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace testutil {

namespace fs = std::filesystem;

// A fresh temporary folder removed at scope exit.
struct TempDir {
  fs::path path;
  TempDir() {
    char tmpl[] = "/tmp/teleintent-test-XXXXXX";
    path = ::mkdtemp(tmpl);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  std::string operator/(const std::string& name) const { return (path / name).string(); }
};

inline std::string read_file(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline void write_file(const std::string& p, const std::string& s) {
  std::ofstream out(p, std::ios::binary);
  out << s;
}

struct CliResult {
  int status;
  std::string out;  // stdout
  std::string err;  // stderr
};

// Runs a shell command line (test-written, never data), capturing its exit status, stdout and stderr.
inline CliResult run_shell(const std::string& cmdline) {
  TempDir t;
  const std::string cmd = cmdline + " >'" + (t / "out") + "' 2>'" + (t / "err") + "'";
  const int raw = std::system(cmd.c_str());
  return {WIFEXITED(raw) ? WEXITSTATUS(raw) : 128 + WTERMSIG(raw), read_file(t / "out"), read_file(t / "err")};
}

// Runs the teleintent binary with `args` (a shell-quoted string) in `cwd`.
inline CliResult run_cli(const std::string& args, const std::string& cwd = TELEINTENT_SOURCE_DIR,
                         const std::string& env = "") {
  return run_shell("cd '" + cwd + "' && " + env + " '" + std::string(TELEINTENT_CLI) + "' " + args);
}

// Runs a command line of the repository's own tools (e.g. scripts/*.py), in the source folder.
inline CliResult run_program(const std::string& cmdline) {
  return run_shell("cd '" + std::string(TELEINTENT_SOURCE_DIR) + "' && " + cmdline);
}

// The one folder RUNS_DIR/<prefix>* (fails the test when there are 0 or 2+).
inline std::string only_run(const std::string& runs_dir, const std::string& prefix) {
  std::vector<std::string> found;
  for (auto& e : fs::directory_iterator(runs_dir))
    if (e.path().filename().string().rfind(prefix, 0) == 0) found.push_back(e.path().string());
  REQUIRE(found.size() == 1);
  return found[0];
}

inline std::string fixture(const std::string& rel) { return std::string(TELEINTENT_FIXTURES) + "/" + rel; }

// A free TCP port on 127.0.0.1 (bound, read back, released).
inline int free_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof a;
  REQUIRE(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
  REQUIRE(::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0);
  ::close(fd);
  return ntohs(a.sin_port);
}

// A shell command in the background; wait() returns its exit status.
struct Background {
  pid_t pid;
  explicit Background(const std::string& cmd) {
    pid = ::fork();
    if (pid == 0) {
      ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
      ::_exit(127);
    }
  }
  void signal(int sig) const {
    if (!reaped) ::kill(pid, sig);
  }
  int wait() const {
    int st = 0;
    ::waitpid(pid, &st, 0);
    reaped = true;
    return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  }
  mutable bool reaped = false;
};

// Interrupts and reaps a Background process at scope exit (also when a
// REQUIRE fails), unless it was waited for already.
struct StopOnExit {
  const Background& b;
  ~StopOnExit() {
    if (!b.reaped) b.signal(SIGINT), b.wait();
  }
};

// Tiny trained target runs on `file` (a Beta-LSTM, then the blended MLP over
// it) in `runs_dir`; returns the blended_mlp run folder.
inline std::string train_tiny_target(const std::string& file, const std::string& runs_dir) {
  const std::string runs = " --set runs_dir=" + runs_dir;
  auto tr = run_cli("train -q --config configs/models/beta_lstm.yaml --set data.file=" + file + runs +
                    " --set model.hidden=8 --set model.dense1=8 --set model.dense2=4 --set data.lookback=3 --set train.epochs=1");
  INFO(tr.err);
  REQUIRE(tr.status == 0);
  tr = run_cli("train -q --config configs/models/blended_mlp.yaml" + runs + " --set train.epochs=1");
  INFO(tr.err);
  REQUIRE(tr.status == 0);
  return only_run(runs_dir, "blended_mlp-");
}

// Tiny trained grasp runs on `file` (the autoencoder, then the LSTM-MDN on its
// frozen encoder) in `runs_dir`; returns the lstm_mdn run folder.
inline std::string train_tiny_grasp(const std::string& file, const std::string& runs_dir) {
  const std::string runs = " --set runs_dir=" + runs_dir;
  auto tr = run_cli("train -q --config configs/models/autoencoder.yaml --set data.file=" + file + runs +
                    " --set train.epochs=1 --set train.batch_size=16 --set data.stride=14 --set model.c1=4 --set model.c2=4"
                    " --set model.c3=8 --set model.c4=8 --set model.feature=16 --set model.hidden=8");
  INFO(tr.err);
  REQUIRE(tr.status == 0);
  tr = run_cli("train -q --config configs/models/lstm_mdn.yaml" + runs + " --set train.epochs=1 --set model.hand_hidden=8"
               " --set model.dense=16 --set model.encoder=true --set model.scene=latent --set model.mask_prior=false");  // the thesis's net: the encoder path is what the callers test
  INFO(tr.err);
  REQUIRE(tr.status == 0);
  return only_run(runs_dir, "lstm_mdn-");
}

}  // namespace testutil
