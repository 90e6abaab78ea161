#include "teleintent/eval/episode_plots.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <unordered_set>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "teleintent/core/error.h"
#include "teleintent/core/plot.h"
#include "teleintent/eval/png_file.h"

namespace fs = std::filesystem;

namespace teleintent::eval {

namespace {

void write_text(const std::string& path, const std::string& s) { write_file_atomic(path, s); }

std::string cylinders(const std::vector<data::Cylinder>& c) {
  std::ostringstream o;
  for (const auto& x : c) o << x.x << ' ' << x.y << ' ' << x.radius << '\n';
  if (c.empty()) o << "NaN NaN NaN\n";  // gnuplot needs at least one row
  return o.str();
}

std::string plot_one(const data::Episode& ep, const std::string& dir) {
  const std::string base = "episode_" + plot::file_name(ep.name);
  std::ostringstream traj, speed;
  const int64_t T = ep.num_samples();
  for (int64_t t = 0; t < T; ++t) {
    traj << ep.effector_position[t][0] << ' ' << ep.effector_position[t][1] << ' ' << int(ep.hand_tracked[t]) << '\n';
    if (t > 0) {
      const double dx = ep.effector_position[t][0] - ep.effector_position[t - 1][0];
      const double dy = ep.effector_position[t][1] - ep.effector_position[t - 1][1];
      speed << ep.time[t] << ' ' << std::hypot(dx, dy) / (ep.time[t] - ep.time[t - 1]) << ' ' << ep.hand_grab[t] << '\n';
    }
  }
  write_text(dir + "/" + base + "_traj.dat", traj.str());
  write_text(dir + "/" + base + "_speed.dat", speed.str());
  std::vector<data::Cylinder> target{ep.scene.objects[ep.target]};
  write_text(dir + "/" + base + "_objects.dat", cylinders(ep.scene.objects));
  write_text(dir + "/" + base + "_target.dat", cylinders(target));
  write_text(dir + "/" + base + "_obstacles.dat", cylinders(ep.scene.obstacles));
  std::ostringstream pts;
  pts << ep.scene.start[0] << ' ' << ep.scene.start[1] << "\n" << ep.scene.goal[0] << ' ' << ep.scene.goal[1] << "\n";
  write_text(dir + "/" + base + "_points.dat", pts.str());
  const double t_grab = ep.grab_step >= 0 ? ep.time[ep.grab_step] : -1;
  std::ostringstream gp;
  gp << "# Episode " << plot::text(ep.name) << " (group " << plot::text(ep.group) << ", target " << ep.target << ")\n"
     << "set terminal pngcairo size 1400,600 font ',11' noenhanced\n"
     << "set output '" << base << ".png'\n"
     << "set multiplot layout 1,2 title 'episode " << plot::text(ep.name) << " - " << plot::text(ep.group) << "'\n"
     << "set size ratio -1\nset xlabel 'x (m)'\nset ylabel 'y (m)'\nset key bottom right\nset grid\n"
     << "plot '" << base << "_obstacles.dat' using 1:2:3 with circles fs solid 0.6 lc rgb '#3060d0' title 'obstacles', \\\n"
     << "     '" << base << "_objects.dat' using 1:2:3 with circles fs solid 0.6 lc rgb '#d03030' title 'objects', \\\n"
     << "     '" << base << "_target.dat' using 1:2:3 with circles fs solid 0.9 lc rgb '#e0c000' title 'target', \\\n"
     << "     '" << base << "_points.dat' every ::1::1 using 1:2 with points pt 7 ps 3 lc rgb '#30b030' title 'place goal', \\\n"
     << "     '" << base << "_points.dat' every ::0::0 using 1:2 with points pt 5 ps 1.5 lc rgb 'black' title 'start', \\\n"
     << "     '" << base << "_traj.dat' using 1:2 with lines lw 2 lc rgb 'black' title 'gripper', \\\n"
     << "     '" << base << "_traj.dat' using ($3==0?$1:NaN):2 with points pt 6 lc rgb 'red' title 'tracking lost'\n"
     << "set size noratio\nset xlabel 'time (s)'\nset ylabel 'speed (m/s)'\nset y2label 'grab'\nset y2range [0:1.05]\n"
     << "set y2tics\nset key top right\n";
  if (t_grab > 0) gp << "set arrow from " << t_grab << ", graph 0 to " << t_grab << ", graph 1 nohead dt 2 lc rgb 'gray'\n";
  gp << "plot '" << base << "_speed.dat' using 1:2 with lines lw 2 lc rgb 'black' title 'effector speed', \\\n"
     << "     '" << base << "_speed.dat' using 1:3 axes x1y2 with lines lc rgb '#d07000' title 'grab'\n"
     << "unset multiplot\n";
  plot::render(dir, base, gp.str());
  return (fs::path(dir) / (base + ".png")).string();
}

// Depth frames (start, 1/3, 2/3 of the way, contact) in false colour (invalid
// = black), the object mask, and the contact pixel (cross) and palm normal.
std::string plot_grasp_frames(const data::Episode& ep, const std::string& dir) {
  const auto& g = ep.grasp;
  const int H = static_cast<int>(g.height), W = static_cast<int>(g.width), scale = std::max(1, 300 / std::max(H, W));
  const int64_t c = std::clamp<int64_t>(g.contact_step, 0, ep.num_samples() - 1);
  const std::vector<int64_t> steps{0, c / 3, 2 * c / 3, c};
  uint16_t lo = 65535, hi = 0;
  for (int64_t k : steps)
    for (int i = 0; i < H * W; ++i) {
      const uint16_t d = g.depth[k * H * W + i];
      if (d) lo = std::min(lo, d), hi = std::max(hi, d);
    }
  std::vector<cv::Mat> tiles;
  auto mark = [&](cv::Mat& m) {
    const cv::Point p(int(g.contact_pixel[0] * scale), int(g.contact_pixel[1] * scale));
    cv::drawMarker(m, p, cv::Scalar(255, 255, 255), cv::MARKER_CROSS, 14, 2);
  };
  for (int64_t k : steps) {
    cv::Mat d(H, W, CV_16U, const_cast<uint16_t*>(g.depth.data() + k * H * W)), d8, col;
    d.convertTo(d8, CV_8U, -255.0 / std::max(1, hi - lo), 255.0 + 255.0 * lo / std::max(1, hi - lo));  // near = bright
    cv::applyColorMap(d8, col, cv::COLORMAP_JET);
    col.setTo(cv::Scalar(0, 0, 0), d == 0);
    cv::resize(col, col, cv::Size(W * scale, H * scale), 0, 0, cv::INTER_NEAREST);
    if (k == c) mark(col);
    cv::putText(col, "t=" + std::to_string(ep.time[k]).substr(0, 4) + "s", {5, 18}, cv::FONT_HERSHEY_SIMPLEX, 0.5,
                cv::Scalar(255, 255, 255), 1);
    tiles.push_back(col);
  }
  cv::Mat mask(H, W, CV_8U, const_cast<uint8_t*>(g.mask.data() + c * H * W)), m8, mcol;
  m8 = mask * 255;
  cv::cvtColor(m8, mcol, cv::COLOR_GRAY2BGR);
  cv::resize(mcol, mcol, cv::Size(W * scale, H * scale), 0, 0, cv::INTER_NEAREST);
  mark(mcol);
  cv::putText(mcol, "mask, contact (" + g.grasp_type + ")", {5, 18}, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 255), 1);
  tiles.push_back(mcol);
  cv::Mat row;
  cv::hconcat(tiles, row);
  const std::string path = (fs::path(dir) / ("frames_" + plot::file_name(ep.name) + ".png")).string();
  write_png(path, row);
  return path;
}

}  // namespace

std::vector<std::string> plot_episodes(const data::Dataset& ds, const std::string& dir, int n) {
  // before any file: without gnuplot, nothing would be drawn but its scripts and data would be left
  if (!plot::gnuplot_available()) throw IoError("gnuplot not found (install gnuplot-nox): cannot draw episodes into " + dir);
  std::error_code ec;
  const bool made = !fs::exists(dir, ec);
  fs::create_directories(dir, ec);
  if (ec) throw IoError(dir + ": cannot create plot folder: " + ec.message());
  std::unordered_set<std::string> test(ds.splits.test.begin(), ds.splits.test.end());
  std::vector<const data::Episode*> chosen;
  std::set<std::string> groups_done;
  // test episodes of groups not drawn yet, the other test episodes, episodes of groups not drawn yet, any
  for (int pass = 0; pass < 4 && static_cast<int>(chosen.size()) < n; ++pass) {
    for (const auto& ep : ds.episodes) {
      if (static_cast<int>(chosen.size()) >= n) break;
      const bool in_test = test.empty() || test.count(ep.name);
      const bool new_group = !groups_done.count(ep.group);
      bool take = pass == 0 ? (in_test && new_group) : pass == 1 ? in_test : pass == 2 ? new_group : true;
      for (auto* c : chosen) take &= c != &ep;
      if (!take) continue;
      chosen.push_back(&ep);
      groups_done.insert(ep.group);
    }
  }
  std::set<std::string> before;  // a failed call removes what it added, not what was there
  for (const auto& e : fs::directory_iterator(dir, ec)) before.insert(e.path().filename().string());
  std::vector<std::string> out;
  try {
    for (const auto* ep : chosen) {
      out.push_back(plot_one(*ep, dir));
      if (ds.info.scenario == data::Scenario::kGrasp && ep->grasp.has_images) out.push_back(plot_grasp_frames(*ep, dir));
    }
  } catch (...) {
    std::vector<fs::path> added;
    for (const auto& e : fs::directory_iterator(dir, ec))
      if (!before.count(e.path().filename().string()) && e.is_regular_file(ec)) added.push_back(e.path());
    for (const auto& p : added) fs::remove(p, ec);
    if (made) fs::remove(dir, ec);  // the folder this call made (fs::remove leaves it when not empty)
    throw;
  }
  return out;
}

}  // namespace teleintent::eval
