#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>
#include <malloc.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <thread>

#include "teleintent/core/allocator.h"
#include "teleintent/core/error.h"
#include "teleintent/core/hash.h"
#include "teleintent/core/plot.h"
#include "teleintent/core/process.h"
#include "teleintent/core/progress.h"
#include "teleintent/core/rng.h"
#include "teleintent/core/run_dir.h"
#include "teleintent/core/stats.h"
#include "teleintent/core/table.h"
#include "teleintent/core/text.h"
#include "teleintent/core/threads.h"
#include "test_util.h"

using namespace teleintent;
using testutil::TempDir;

TEST_CASE("random streams are reproducible and independent per stream id", "[core]") {
  Rng a(42, 7), b(42, 7), c(42, 8), d(43, 7);
  for (int i = 0; i < 100; ++i) {
    const uint64_t x = a.next_u64();
    CHECK(x == b.next_u64());
    CHECK(x != c.next_u64());
    CHECK(x != d.next_u64());
  }
}

TEST_CASE("random draws have the requested distribution", "[core]") {
  Rng r(1);
  const int n = 200000;
  double s = 0, s2 = 0, u = 0;
  int64_t lo = 0, hi = 0;
  for (int i = 0; i < n; ++i) {
    const double x = r.normal(2.0, 0.5);
    s += x;
    s2 += x * x;
    const double v = r.uniform();
    REQUIRE(v >= 0.0);
    REQUIRE(v < 1.0);
    u += v;
    const int64_t k = r.uniform_int(-1, 1);
    REQUIRE(k >= -1);
    REQUIRE(k <= 1);
    lo += k == -1;
    hi += k == 1;
  }
  const double mean = s / n, sd = std::sqrt(s2 / n - mean * mean);
  CHECK(mean == Approx(2.0).margin(0.01));
  CHECK(sd == Approx(0.5).margin(0.005));
  CHECK(u / n == Approx(0.5).margin(0.005));
  CHECK(lo / double(n) == Approx(1.0 / 3).margin(0.01));
  CHECK(hi / double(n) == Approx(1.0 / 3).margin(0.01));
  double e = 0;
  for (int i = 0; i < n; ++i) e += r.exponential(4.0);
  CHECK(e / n == Approx(0.25).margin(0.005));
}

TEST_CASE("quantiles, median and bootstrap intervals", "[core]") {
  std::vector<double> x{5, 1, 3, 2, 4};
  CHECK(stats::median(x) == 3.0);
  CHECK(stats::quantile(x, 0.0) == 1.0);
  CHECK(stats::quantile(x, 1.0) == 5.0);
  CHECK(stats::quantile(x, 0.25) == 2.0);
  CHECK(stats::stddev({1, 2, 3, 4}) == Approx(1.2909944));
  std::vector<double> y;
  Rng r(3);
  for (int i = 0; i < 200; ++i) y.push_back(r.normal(0.7, 0.1));
  const auto ci = stats::bootstrap_mean(y, 9);
  CHECK(ci.lo < ci.estimate);
  CHECK(ci.estimate < ci.hi);
  CHECK(ci.hi - ci.lo == Approx(2 * 1.96 * 0.1 / std::sqrt(200.0)).epsilon(0.2));
  const auto again = stats::bootstrap_mean(y, 9);
  CHECK(again.lo == ci.lo);
  CHECK(again.hi == ci.hi);
}

TEST_CASE("atomic writes replace the file and never leave a partial one", "[core]") {
  TempDir t;
  const std::string p = t / "result.txt";
  write_file_atomic(p, "first");
  write_file_atomic(p, "second");
  CHECK(testutil::read_file(p) == "second");
  size_t n = 0;
  for (auto& e : std::filesystem::directory_iterator(t.path)) n += e.is_regular_file();
  CHECK(n == 1);
  CHECK_THROWS_AS(write_file_atomic(t / "missing/dir/x.txt", "x"), IoError);
  // two threads replacing one file: each write is whole, none fails, no temporary is left
  const std::string a(1 << 16, 'a'), b(1 << 16, 'b');
  std::atomic<int> failures{0};
  auto writer = [&](const std::string& text) {
    for (int i = 0; i < 100; ++i) try {
        write_file_atomic(p, text);
      } catch (const Error&) {
        ++failures;
      }
  };
  std::thread ta(writer, a), tb(writer, b);
  ta.join(), tb.join();
  CHECK(failures == 0);
  const std::string last = testutil::read_file(p);
  CHECK((last == a || last == b));
  n = 0;
  for (auto& e : std::filesystem::directory_iterator(t.path)) n += e.is_regular_file();
  CHECK(n == 1);
}

TEST_CASE("progress lines report count, rate and ETA", "[core]") {
  Progress p("work", 10, nullptr);
  p.add(4);
  const std::string line = p.line();
  CHECK_THAT(line, Catch::StartsWith("work 4/10 ( 40%)"));
  CHECK_THAT(line, Catch::Contains("/s") && Catch::Contains("ETA"));
  CHECK(Progress::format_duration(75) == "1m15s");
  CHECK(Progress::format_duration(7300) == "2h01m");
}

TEST_CASE("run folders hold the resolved config, command line and commit", "[core]") {
  TempDir t;
  const auto a = create_run_dir(t / "runs", "demo", "seed: 1\n", {"teleintent", "simulate", "--set", "a=b c"});
  const auto b = create_run_dir(t / "runs", "demo", "seed: 2\n", {"teleintent"});
  CHECK(a.dir != b.dir);
  CHECK_THAT(a.dir, Catch::Contains("/runs/demo-"));
  CHECK(testutil::read_file(a.dir + "/config.yaml") == "seed: 1\n");
  CHECK(testutil::read_file(a.dir + "/command.txt") == "teleintent simulate --set 'a=b c'\n");
  CHECK(testutil::read_file(a.dir + "/git_commit.txt").size() > 1);
}

TEST_CASE("with_file names the file in a data error that does not, and passes other errors", "[core]") {
  CHECK_THROWS_WITH(with_file("a.h5", [] { throw DataError("episode 'x': bad"); }), "a.h5: episode 'x': bad");
  CHECK_THROWS_WITH(with_file("a.h5", [] { throw DataError("a.h5: bad"); }), "a.h5: bad");
  CHECK_THROWS_AS(with_file("a.h5", [] { throw DataError("bad"); }), DataError);
  CHECK_THROWS_WITH(with_file("a.h5", [] { throw ConfigError("key 'k': bad"); }), "key 'k': bad");
  CHECK(with_file("a.h5", [] { return 7; }) == 7);
}

TEST_CASE("values quoted in error lines are cut at a character boundary, with their length", "[core]") {
  CHECK(clip_value("short") == "short");
  CHECK(clip_value(std::string(80, 'a')) == std::string(80, 'a'));
  CHECK(clip_value(std::string(81, 'a')) == std::string(80, 'a') + "... (81 bytes)");
  // a two-byte character across the cut is left out whole, not split
  const std::string umlaut = std::string(79, 'a') + "\xC3\xA4" + "bbb";
  CHECK(clip_value(umlaut) == std::string(79, 'a') + "... (84 bytes)");
  CHECK(clip_value("abcdef", 3) == "abc... (6 bytes)");
}

TEST_CASE("tables are written as Markdown, CSV and JSON; a label with '|' or a line break keeps its row", "[core]") {
  const tables::Table t{"T", {"Label", "Rate"}, {{"a|b\nc", "81.5"}, {"plain", "nan"}}, "note"};
  CHECK(t.markdown() == "### T\n\n| Label | Rate |\n|---|---|\n| a\\|b c | 81.5 |\n| plain | nan |\n\nnote\n");
  CHECK(t.csv() == "Label,Rate\n\"a|b\nc\",81.5\nplain,nan\n");
  const auto j = nlohmann::json::parse(t.json());
  CHECK(j["rows"][0]["Label"] == "a|b\nc");
  CHECK(j["rows"][0]["Rate"] == 81.5);
  CHECK(j["rows"][1]["Rate"].is_null());
}

TEST_CASE("latest is the newest run folder of the name, by its time and sequence number, not the greatest name", "[core]") {
  TempDir t;
  const auto make = [&](const std::string& n, bool best = true) {
    std::filesystem::create_directories(t / ("runs/" + n));
    if (best) testutil::write_file(t / ("runs/" + n + "/best.pt"), "x");
  };
  make("beta_lstm-20261223-204016");
  make("beta_lstm-tiny-20261223-204014");  // another run name that begins with beta_lstm-: not a candidate
  CHECK(latest_run(t / "runs", "beta_lstm", "best.pt") == t / "runs/beta_lstm-20261223-204016");
  CHECK(latest_run(t / "runs", "beta_lstm-tiny", "best.pt") == t / "runs/beta_lstm-tiny-20261223-204014");
  make("beta_lstm-20261223-204016-9");
  make("beta_lstm-20261223-204016-10");  // the same second: -10 is after -9
  CHECK(latest_run(t / "runs", "beta_lstm", "best.pt") == t / "runs/beta_lstm-20261223-204016-10");
  make("beta_lstm-20261224-000000", false);  // newer, but without best.pt
  make("beta_lstm-20261224-0000");           // not a stamp
  testutil::write_file(t / "runs/beta_lstm-20261224-0000/best.pt", "x");
  CHECK(latest_run(t / "runs", "beta_lstm", "best.pt") == t / "runs/beta_lstm-20261223-204016-10");
  CHECK_THROWS_WITH(latest_run(t / "runs", "lstm", "best.pt"), Catch::Contains("no run folder"));
}

TEST_CASE("a failed command's run folders go, but not one that holds a training checkpoint", "[core]") {
  namespace fs = std::filesystem;
  TempDir t;
  const auto empty = create_run_dir(t / "runs", "demo", "seed: 1\n", {"teleintent"});
  const auto trained = create_run_dir(t / "runs", "demo", "seed: 1\n", {"teleintent"});
  testutil::write_file(trained.dir + "/last.pt", "checkpoint");
  const auto folds = create_run_dir(t / "runs", "demo", "seed: 1\n", {"teleintent"});
  fs::create_directories(folds.dir + "/folds/fold_0");
  const std::string given = t / "given";
  fs::create_directories(given);
  remember_new_run_dir(given);
  testutil::write_file(t / "runs/other.txt", "not a run of this process");
  discard_unfinished_run_dirs();
  CHECK_FALSE(fs::exists(empty.dir));
  CHECK_FALSE(fs::exists(given));
  CHECK(fs::exists(trained.dir + "/last.pt"));
  CHECK(fs::exists(folds.dir + "/folds/fold_0"));
  CHECK(fs::exists(t / "runs/other.txt"));
  // the list is cleared: a later call removes nothing made before it
  fs::create_directories(empty.dir);
  discard_unfinished_run_dirs();
  CHECK(fs::exists(empty.dir));
}

TEST_CASE("thread settings reach torch and OpenBLAS", "[core]") {
  apply_thread_settings({1, 1});
  CHECK(torch_threads() == 1);
  CHECK(blas_threads() == 1);  // libopenblas0-pthread is a project dependency
  apply_thread_settings({2, 1});
  CHECK(torch_threads() == 2);
  apply_thread_settings({1, 2});
  CHECK(blas_threads() == 2);
  apply_thread_settings({1, 1});
}

namespace {
// Sets (or, for nullptr, removes) an environment variable for one scope.
struct ScopedEnv {
  std::string name;
  std::string old;
  bool had;
  ScopedEnv(const char* n, const char* value) : name(n), had(std::getenv(n) != nullptr) {
    if (had) old = std::getenv(n);
    value ? ::setenv(n, value, 1) : ::unsetenv(n);
  }
  ~ScopedEnv() { had ? ::setenv(name.c_str(), old.c_str(), 1) : ::unsetenv(name.c_str()); }
};
}  // namespace

TEST_CASE("the allocator tuning keeps blocks of training steps in the heap unless the environment says no", "[core]") {
  ScopedEnv glibc("GLIBC_TUNABLES", nullptr);
  {
    ScopedEnv env("TELEINTENT_MALLOC", "sytem");
    const auto a = tune_allocator();
    CHECK(a.bad_value);
    CHECK_FALSE(a.applied);
    CHECK(a.reason == "environment variable TELEINTENT_MALLOC='sytem': expected tuned or system");
  }
  {
    ScopedEnv env("TELEINTENT_MALLOC", "system");
    const auto a = tune_allocator();
    CHECK_FALSE(a.applied);
    CHECK_FALSE(a.bad_value);
    CHECK(allocator_tuning().reason == a.reason);
  }
  {
    ScopedEnv env("TELEINTENT_MALLOC", nullptr);
    ScopedEnv user("GLIBC_TUNABLES", "glibc.malloc.arena_max=2");
    CHECK_FALSE(tune_allocator().applied);
  }
  ScopedEnv env("TELEINTENT_MALLOC", "tuned");
  const auto a = tune_allocator();
#if defined(__SANITIZE_ADDRESS__)
  // AddressSanitizer's allocator replaces glibc's, and its mallopt refuses every setting.
  CHECK_FALSE(a.applied);
  CHECK(a.reason == "mallopt refused the thresholds (another allocator?): its defaults");
  return;
#endif
  REQUIRE(a.applied);
  CHECK(allocator_tuning().applied);
  // glibc's own threshold never exceeds 32 MB: a 64 MB block would be mmapped
  // and, once freed, unmapped. Tuned, it comes from the heap and stays there.
  const std::size_t block = 64u << 20;
  const auto mapped_before = ::mallinfo2().hblks;
  void* p = std::malloc(block);
  REQUIRE(p != nullptr);
  std::memset(p, 1, block);
  CHECK(::mallinfo2().hblks == mapped_before);
  std::free(p);
  CHECK(::mallinfo2().fordblks >= block);
}

TEST_CASE("content hashes are deterministic, sensitive to every byte and to the split of the input", "[core]") {
  using teleintent::Hasher;
  std::string s(1000, 'a');
  const uint64_t h0 = Hasher().add(s).value();
  CHECK(Hasher().add(s).value() == h0);
  for (size_t i : {size_t(0), size_t(7), size_t(8), size_t(999)}) {
    std::string u = s;
    u[i] = 'b';
    CHECK(Hasher().add(u).value() != h0);
  }
  CHECK(Hasher().add(std::string("ab")).add(std::string("c")).value() !=
        Hasher().add(std::string("a")).add(std::string("bc")).value());
  CHECK(Hasher().add(s).hex().size() == 16);
  // high bits reach the low ones: flipping bit 63 of two consecutive words must not cancel out
  uint64_t w[2] = {1, 2}, v[2] = {1ull ^ (1ull << 63), 2ull ^ (1ull << 63)};
  CHECK(Hasher().add(w, sizeof w).value() != Hasher().add(v, sizeof v).value());
  testutil::TempDir t;
  testutil::write_file(t / "f", s);
  CHECK(teleintent::file_hash(t / "f") == h0);  // one block: the same as hashing the bytes
  CHECK_THROWS_AS(teleintent::file_hash(t / "missing"), teleintent::IoError);
}

TEST_CASE("external programs get their arguments as they are, without a shell", "[core]") {
  using namespace teleintent;
  ProcessOptions o;
  o.capture = true;
  const std::string nasty = "a'b\"; echo INJECTED `id` $(id)\nsecond line";
  const auto r = run_process({"printf", "%s", nasty}, o);
  CHECK(r.status == 0);
  CHECK(r.out == nasty);
  CHECK(run_process({"false"}).status == 1);
  CHECK(run_process({"/nonexistent/program"}).status == -1);
  CHECK(program_available("printf"));
  CHECK_FALSE(program_available("no-such-program-teleintent"));
  testutil::TempDir t;
  o.cwd = t.path.string();
  CHECK(run_process({"pwd"}, o).out == std::filesystem::canonical(t.path).string() + "\n");
}

TEST_CASE("a plot reaches NAME.png only complete; a failed render keeps the old one and leaves no temporary", "[core]") {
  REQUIRE(plot::gnuplot_available());  // scripts/setup.sh installs it
  TempDir t;
  auto files = [&] {
    std::vector<std::string> names;
    for (const auto& e : std::filesystem::directory_iterator(t.path)) names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
  };
  const std::string head = "set terminal pngcairo size 200,100\nset output 'fig.png'\n";
  plot::render(t.path.string(), "fig", head + "plot x\n");
  CHECK(files() == std::vector<std::string>{"fig.gp", "fig.png"});
  const std::string png = testutil::read_file(t / "fig.png");
  CHECK(png.substr(1, 3) == "PNG");
  CHECK(testutil::read_file(t / "fig.gp") == head + "plot x\n");  // the kept script names fig.png, for a re-render
  // gnuplot fails after it has opened its output: fig.png is the previous one
  CHECK_THROWS_WITH(plot::render(t.path.string(), "fig", head + "plot x\nplot no_such_function(x)\n"),
                    Catch::Contains(t / "fig.gp") && Catch::Contains("gnuplot failed (see"));
  CHECK(testutil::read_file(t / "fig.png") == png);
  CHECK(files() == std::vector<std::string>{"fig.gp", "fig.gp.log", "fig.png"});
  const std::string log = testutil::read_file(t / "fig.gp.log");
  CHECK_THAT(log, Catch::Contains("\"fig.gp\"") && !Catch::Contains(".tmp."));  // the kept script, whose lines they are
  CHECK_THROWS_AS(plot::render(t.path.string(), "other", head + "plot x\n"), std::logic_error);  // writes no other.png
}

TEST_CASE("names from data become safe file names and gnuplot text", "[core]") {
  using namespace teleintent;
  CHECK(plot::file_name("ep_000001") == "ep_000001");
  const std::string bad = plot::file_name("z'; touch PWNED; echo '");
  CHECK(bad.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-.") == std::string::npos);
  CHECK(bad != plot::file_name("z__ touch PWNED_ echo _"));  // the hash keeps changed names apart
  CHECK(plot::file_name("..")[0] != '.');
  CHECK(plot::file_name("").size() > 0);
  CHECK(plot::text("it's") == "it''s");
  CHECK(plot::text("a\nb`id`") == "a b id ");
}
