// teleintent_ros: the run-time target predictor as a ROS 1 node (docs/ros.md).
//   teleintent_ros --run experiments/runs/blended_mlp-... --spec configs/import/rosbag_pick_place.yaml
// ROS remappings (topic:=other, __name:=...) are taken by ros::init first.
#include <CLI/CLI.hpp>
#include <ros/names.h>
#include <ros/ros.h>

#include <cstdio>

#include "../cli_checks.h"
#include "teleintent/assist/arbitration.h"
#include "teleintent/core/allocator.h"
#include "teleintent/core/error.h"
#include "teleintent/core/threads.h"
#include "teleintent/ros/node.h"

namespace {
// What CLI11 does not check, checked before the node waits for the ROS master:
// a bad value would otherwise show only at shutdown (--stats) or after the
// wait (--ns). (--sync-wait nan, which would wait forever, is refused by its
// option check.)
void check_options(const teleintent::ros1::NodeOptions& o) {
  using teleintent::ConfigError;
  std::string why;
  if (o.ns.empty() || !::ros::names::validate(o.ns, why))
    throw ConfigError("--ns '" + o.ns + "': expected a ROS namespace such as /teleintent" + (why.empty() ? "" : " (" + why + ")"));
  if (o.stats.empty()) return;
  teleintent::check_output_writable(o.stats);  // not a folder, device or pipe, in a writable folder
}

}  // namespace

int main(int argc, char** argv) {
  using namespace teleintent;
  if (const auto a = tune_allocator(); a.bad_value) {  // docs/performance.md "Allocator"
    std::fprintf(stderr, "teleintent_ros: error: %s\n", a.reason.c_str());
    return kExitUsage;
  }
  ::ros::init(argc, argv, "teleintent");  // removes the ROS arguments from argv
  CLI::App app{"teleintent_ros: object probabilities and RViz markers from live hand topics"};
  ros1::NodeOptions o;
  std::string backend = "auto";
  app.add_option("--run", o.run_dir, "blended_mlp run folder (its Beta-LSTM run is found from it)")
      ->required()
      ->check(cli::non_empty())->check(CLI::ExistingDirectory);
  app.add_option("--spec", o.spec, "topic spec (YAML): topics, field paths, units, frame, scene")
      ->required()
      ->check(cli::non_empty())->check(CLI::ExistingFile);
  app.add_option("--ns", o.ns, "namespace of the published topics")->capture_default_str()->check(cli::non_empty());
  app.add_option("--sync-wait", o.sync_wait, "seconds a hand sample may wait for every companion field to reach its time")
      ->check(cli::finite_range(0.0, 60.0))
      ->capture_default_str();
  app.add_option("--backend", backend, "auto (default: fused where the run's kind has it), fused or libtorch")
      ->check(cli::non_empty())->check(CLI::IsMember({"auto", "fused", "libtorch"}));
  app.add_option("--stats", o.stats, "JSON file of sample count and latency percentiles, written at shutdown")
      ->check(cli::non_empty());
  app.add_option("--queue", o.queue, "subscriber queue length")->check(cli::int_range(1, 100000))->capture_default_str();
  auto* assist = app.add_option("--assist", o.assist,
                 "also publish the arbitrated command of shared autonomy on <ns>/cmd_assist (geometry_msgs/Twist) and "
                 "<ns>/assist: ramp, entropy, concentration or handover (docs/assist.md)")
      ->check(cli::non_empty())->check(CLI::IsMember(assist::arbitration_names()));
  app.add_option("--assist-output", o.assist_output, "the prediction that drives assistance: baseline, lstm or blended")
      ->check(cli::non_empty())->check(CLI::IsMember({"baseline", "lstm", "blended"}))
      ->capture_default_str()
      ->needs(assist);
  app.add_option("--assist-config", o.assist_config,
                 "YAML in the assist command's format: assist.arbitration.* and sim.* (teleoperation gain, duration model)")
      ->check(cli::non_empty())->check(CLI::ExistingFile)
      ->needs(assist);
  app.add_flag("--on-object", o.on_object,
               "grasp runs: also publish <ns>/grasp_on_object, the most probable pixel on an object (mixture x the "
               "autoencoder's decoded mask; docs/ros.md)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "teleintent_ros: error: %s (see teleintent_ros --help)\n", e.what());
    return kExitUsage;
  }
  try {
    check_options(o);
    o.backend = runtime::parse_backend(backend, o.run_dir);
    apply_thread_settings(ThreadSettings{});  // one torch and one BLAS thread: a control loop's core
    return ros1::run_node(o);
  } catch (const Error& e) {
    std::fprintf(stderr, "teleintent_ros: error: %s\n", e.what());
    return e.exit_code();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "teleintent_ros: error: %s\n", e.what());
    return 1;
  }
}
