// The evaluation's metric pieces (eval/meters.h) against hand-computed
// values, and the shared figure writer's gnuplot script (eval/figures.h).
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "teleintent/core/error.h"
#include "teleintent/eval/figures.h"
#include "teleintent/eval/meters.h"

using namespace teleintent;
using Catch::WithinAbs;

TEST_CASE("tau bins cover [0, 1] with tau = 1 in the last bin", "[eval_meters]") {
  CHECK(eval::tau_bin(0.0, 20) == 0);
  CHECK(eval::tau_bin(0.05, 20) == 1);
  CHECK(eval::tau_bin(0.999, 20) == 19);
  CHECK(eval::tau_bin(1.0, 20) == 19);
  CHECK(eval::tau_bin(-0.1, 20) == 0);
}

TEST_CASE("normalised time comes from the clock, not the sample index", "[eval_meters]") {
  // a gap between samples 2 and 3 (an import): step 2 is at 0.125 of the span, not 2/3
  const std::vector<double> time{10.0, 10.125, 10.25, 12.0};
  const auto tau = eval::normalised_time(time, 4, 3);
  REQUIRE(tau.size() == 4);
  CHECK(tau[0] == 0.0);
  CHECK(tau[1] == 0.0625);
  CHECK(tau[2] == 0.125);
  CHECK(tau[3] == 1.0);
  CHECK(eval::tau_bin(tau[2], 20) == 2);  // by index it was bin 13
  // before contact: the span ends at the contact step, later steps go past 1
  const auto before = eval::normalised_time(time, 4, 2);
  CHECK(before[1] == 0.5);
  CHECK(before[3] == 8.0);
  // a zero span gives 0 everywhere, never NaN
  for (double v : eval::normalised_time({1.0, 1.0}, 2, 1)) CHECK(v == 0.0);
}

TEST_CASE("the episode correct-rate meter averages per-episode fractions", "[eval_meters]") {
  eval::EpisodeRateMeter m;
  for (bool ok : {true, false, true, true}) m.add(ok);
  m.end_episode();
  for (bool ok : {false, false}) m.add(ok);
  m.end_episode();
  REQUIRE(m.rates().size() == 2);
  CHECK(m.rates()[0] == 0.75);
  CHECK(m.rates()[1] == 0.0);
  const auto i = m.interval(1, 500);
  CHECK_THAT(i.estimate, WithinAbs(0.375, 1e-12));  // the mean of the episodes, not of the 6 steps (0.5)
  CHECK(i.lo <= i.estimate);
  CHECK(i.hi >= i.estimate);
  CHECK(i.lo >= 0.0);
  CHECK(i.hi <= 0.75);
}

TEST_CASE("the bin-curve meter averages per-episode bin means and leaves empty bins NaN", "[eval_meters]") {
  eval::BinCurveMeter m(3);
  m.add(0, 1), m.add(0, 0), m.add(1, 1);
  m.end_episode();
  m.add(0, 0);
  m.end_episode();
  const auto c = m.curve();
  REQUIRE(c.size() == 3);
  CHECK(c[0] == 0.25);  // (0.5 + 0) / 2
  CHECK(c[1] == 1.0);   // only the first episode reaches bin 1
  CHECK(std::isnan(c[2]));
}

TEST_CASE("NLL, Brier and ECE of categorical predictions", "[eval_meters]") {
  const double p[3] = {0.5, 0.25, 0.25};
  eval::NllMeter nll;
  nll.add(p, 1);
  CHECK_THAT(nll.value(), WithinAbs(std::log(4.0), 1e-12));
  const double zero[3] = {1.0, 0.0, 0.0};
  nll.add(zero, 2);  // p = 0 is floored at 1e-12
  CHECK_THAT(nll.value(), WithinAbs((std::log(4.0) - std::log(1e-12)) / 2, 1e-9));

  eval::BrierMeter brier;
  brier.add(p, 3, 0);
  CHECK_THAT(brier.value(), WithinAbs(0.25 + 0.0625 + 0.0625, 1e-12));
  brier.add(zero, 3, 0);
  CHECK_THAT(brier.value(), WithinAbs(0.375 / 2, 1e-12));

  eval::ReliabilityMeter rel(2);
  rel.add(0.9, true), rel.add(0.8, false), rel.add(0.3, true);
  CHECK_THAT(rel.confidence(1), WithinAbs(0.85, 1e-12));
  CHECK_THAT(rel.accuracy(1), WithinAbs(0.5, 1e-12));
  CHECK_THAT(rel.accuracy(0), WithinAbs(1.0, 1e-12));
  CHECK_THAT(rel.ece(), WithinAbs(2.0 / 3 * 0.35 + 1.0 / 3 * 0.7, 1e-12));
  rel.add(1.0, true);  // confidence 1 falls in the last bin
  CHECK_THAT(rel.accuracy(1), WithinAbs(2.0 / 3, 1e-12));
  eval::ReliabilityMeter empty(4);
  CHECK(std::isnan(empty.confidence(0)));
}

TEST_CASE("earliness is the time after the last wrong step", "[eval_meters]") {
  eval::EarlinessMeter m;
  for (double tau : {0.0, 0.5, 1.0}) m.add(true, tau);  // correct throughout: 0
  m.end_episode();
  const bool ok[] = {false, true, false, true, true};
  const double tau[] = {0.0, 0.2, 0.4, 0.6, 0.8};
  for (int i = 0; i < 5; ++i) m.add(ok[i], tau[i]);  // last wrong at 0.4: 0.6
  m.end_episode();
  m.add(true, 0.0), m.add(false, 1.0);  // wrong at the end: 1
  m.end_episode();
  CHECK_THAT(m.mean(), WithinAbs(1.6 / 3, 1e-12));
  CHECK_THAT(m.median(), WithinAbs(0.6, 1e-12));
  CHECK_THAT(m.final_correct(), WithinAbs(2.0 / 3, 1e-12));
}

TEST_CASE("a paired difference is the mean per-episode difference", "[eval_meters]") {
  const auto d = eval::paired_difference({1.0, 0.5, 0.75}, {0.5, 0.5, 0.25}, 7, 1000);
  CHECK_THAT(d.estimate, WithinAbs(1.0 / 3, 1e-12));
  CHECK(d.lo >= 0.0);
  CHECK(d.hi <= 0.5);
}

TEST_CASE("the shared line figure writes one series per method from one data file", "[eval_meters]") {
  eval::LineFigure f{"fig_x", "d.dat", "Title's", "tau", "rate"};
  f.series.push_back({2, "LSTM"});
  f.series.push_back({3, "it's"});
  const auto s = eval::line_script(f);
  CHECK_THAT(s, Catch::Contains("set output 'fig_x.png'\nset title 'Title''s'\n"));
  CHECK_THAT(s, Catch::Contains("set yrange [0:1.05]\n"));
  CHECK_THAT(s, Catch::EndsWith("plot 'd.dat' u 1:2 w lp lw 2 title 'LSTM', '' u 1:3 w lp lw 2 title 'it''s'\n"));
  f.extra_before = "x w l title 'perfect'";
  f.extra_after = "0.9 w l title 'mean'";
  f.series[1].x_column = 4;
  CHECK_THAT(eval::line_script(f), Catch::EndsWith(
                                       "plot x w l title 'perfect', 'd.dat' u 1:2 w lp lw 2 title 'LSTM', '' u 4:3 w lp lw 2 "
                                       "title 'it''s', 0.9 w l title 'mean'\n"));

  const auto dir = std::filesystem::temp_directory_path() / "teleintent_test_figures";
  std::filesystem::create_directories(dir);
  eval::write_columns(dir.string(), "d.dat", {0.25, 0.75}, {{1.0, 0.5}, {NAN, 2.0}});
  std::ifstream in(dir / "d.dat");
  std::stringstream text;
  text << in.rdbuf();
  CHECK(text.str() == "0.25 1 nan\n0.75 0.5 2\n");
  CHECK_THROWS_AS(eval::write_columns(dir.string(), "bad.dat", {0.25, 0.75}, {{1.0}}), Error);
  CHECK_FALSE(std::filesystem::exists(dir / "bad.dat"));
  std::filesystem::remove_all(dir);
}
