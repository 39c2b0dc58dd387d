// Runs the slam_offline binary on the 80-scan CSAIL slice and checks its four output files.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "mrslam/core/types.h"
#include "synthetic_world.h"

namespace {
std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}
}  // namespace

TEST(SlamOffline, WritesTrajectoryMapAndStats) {
  const std::string dir = ::testing::TempDir() + "/mrslam_slam_offline_test/out";
  const std::string params = ::testing::TempDir() + "/mrslam_slam_offline_test.yaml";
  std::ofstream(params) << "particles: 8\nxmin: -20\nymin: -20\nxmax: 20\nymax: 20\nbase_frame: base_link\n";
  const std::string cmd = std::string(MRSLAM_SLAM_OFFLINE) + " " MRSLAM_SOURCE_DIR "/test/data/csail_head80.log --out " +
                          dir + " --params " + params + " --seed 3 --quiet";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;

  // One pose per laser scan, in log order, with the logged timestamps.
  std::ifstream tr(dir + "/trajectory.txt");
  std::string line;
  int n = 0;
  double last_t = -1, t, x, y, th;
  while (std::getline(tr, line)) {
    ASSERT_EQ(std::sscanf(line.c_str(), "%lf %lf %lf %lf", &t, &x, &y, &th), 4) << line;
    EXPECT_GE(t, last_t);
    last_t = t;
    ++n;
  }
  EXPECT_EQ(n, 80);

  // map_server format: P5, values 0 / 254 / 205 only.
  const std::string pgm = slurp(dir + "/map.pgm");
  ASSERT_EQ(pgm.compare(0, 2, "P5"), 0);
  std::istringstream hdr(pgm);
  std::string magic, tok;
  int w = 0, h = 0, maxv = 0;
  hdr >> magic;
  while (hdr >> tok && tok[0] == '#') std::getline(hdr, line);
  w = std::stoi(tok);
  hdr >> h >> maxv;
  hdr.get();
  ASSERT_EQ(maxv, 255);
  ASSERT_GT(w, 0);
  const size_t data_start = static_cast<size_t>(hdr.tellg());
  ASSERT_EQ(pgm.size() - data_start, static_cast<size_t>(w) * h);
  long occ = 0, free = 0;
  for (size_t i = data_start; i < pgm.size(); ++i) {
    const unsigned char v = pgm[i];
    ASSERT_TRUE(v == 0 || v == 254 || v == 205) << static_cast<int>(v);
    occ += v == 0;
    free += v == 254;
  }
  EXPECT_GT(occ, 500);
  EXPECT_GT(free, 10000);
  const std::string yaml = slurp(dir + "/map.yaml");
  EXPECT_NE(yaml.find("image: map.pgm"), std::string::npos);
  EXPECT_NE(yaml.find("resolution: 0.05"), std::string::npos);
  EXPECT_NE(yaml.find("origin: ["), std::string::npos);

  const std::string stats = slurp(dir + "/stats.json");
  for (const char* key : {"\"scans_read\": 80", "\"scans_processed\"", "\"total_seconds\"", "\"ms_per_processed_scan\"",
                          "\"peak_rss_mb\"", "\"conflict_ratio\"", "\"crossing_share\"", "\"lost_track\": false", "\"map_conflict_episodes\": 0", "\"wide_search_updates\": 0", "\"odometry_calibration\": {\"stretches_used\": ", "\"turn_per_metre_rad\": ", "\"placement_odometry\": {\"source\": \"scans\"",
                          "\"ignored_params\": [\"base_frame\"]"})
    EXPECT_NE(stats.find(key), std::string::npos) << key;

  // updates.tsv: a header, then one row per filter update with the diagnostics, as many as
  // stats.json counts.
  std::ifstream ut(dir + "/updates.tsv");
  ASSERT_TRUE(std::getline(ut, line));
  EXPECT_EQ(line, "scan\tstamp\tneff\tscore_ratio\tsupported_hits\tconflicting_hits\tconflict_ratio\tcrossing_beams\tbeams"
                  "\tresampled\twide_search_moved");
  int rows = 0;
  long last_scan = -1;
  while (std::getline(ut, line)) {
    long scan = 0;
    double stamp, neff, ratio, conflict;
    int sup, con, cross, beams, res, moved;
    ASSERT_EQ(std::sscanf(line.c_str(), "%ld %lf %lf %lf %d %d %lf %d %d %d %d", &scan, &stamp, &neff, &ratio, &sup,
                          &con, &conflict, &cross, &beams, &res, &moved), 11)
        << line;
    EXPECT_GE(moved, 0);
    EXPECT_LE(moved, 8);
    EXPECT_GT(scan, last_scan);
    last_scan = scan;
    EXPECT_GT(neff, 0.0);
    EXPECT_LE(neff, 8.0 + 1e-9);
    EXPECT_GE(conflict, 0.0);
    EXPECT_LE(conflict, 1.0);
    EXPECT_LE(cross, beams);
    ++rows;
  }
  const auto updated = stats.find("\"updated\": ");
  ASSERT_NE(updated, std::string::npos);
  EXPECT_EQ(rows, std::stoi(stats.substr(updated + 11)));
  EXPECT_GT(rows, 5);

  // Same seed, same trajectory.
  const std::string first = slurp(dir + "/trajectory.txt");
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  EXPECT_EQ(slurp(dir + "/trajectory.txt"), first);
}

namespace {
std::vector<std::vector<double>> readTrajectory(const std::string& path) {
  std::vector<std::vector<double>> rows;
  std::ifstream tr(path);
  std::string line;
  double t, x, y, th;
  while (std::getline(tr, line))
    if (std::sscanf(line.c_str(), "%lf %lf %lf %lf", &t, &x, &y, &th) == 4) rows.push_back({t, x, y, th});
  return rows;
}
}  // namespace

// The same CSAIL scans as csail_head80.log, as a ROS bag (test/data/csail_200.bag, made by
// carmen_to_bag: LaserScan + tf odom -> base_link + tf_static base_link -> laser): one pose per
// scan, and over the 80 scans both files share, the same trajectory as from the CARMEN log.
TEST(SlamOffline, ReadsARosBag) {
  const std::string base = ::testing::TempDir() + "/mrslam_slam_offline_bag";
  const std::string params = base + ".yaml";
  std::ofstream(params) << "particles: 8\nxmin: -20\nymin: -20\nxmax: 20\nymax: 20\n"
                           "odom_frame: odom\nbase_frame: base_link\n";
  const std::string bag_cmd = std::string(MRSLAM_SLAM_OFFLINE) + " " MRSLAM_SOURCE_DIR "/test/data/csail_200.bag --out " +
                              base + "/bag --params " + params + " --seed 3 --quiet";
  ASSERT_EQ(std::system(bag_cmd.c_str()), 0) << bag_cmd;
  const std::string stats = slurp(base + "/bag/stats.json");
  for (const char* key : {"\"input\": \"rosbag\"", "\"scans_read\": 200", "\"scans_without_odometry\": 0",
                          "\"lost_track\": false"})
    EXPECT_NE(stats.find(key), std::string::npos) << key << "\n" << stats;
  const auto bag = readTrajectory(base + "/bag/trajectory.txt");
  ASSERT_EQ(bag.size(), 200u);
  EXPECT_NE(slurp(base + "/bag/map.yaml").find("resolution: 0.05"), std::string::npos);

  const std::string log_cmd = std::string(MRSLAM_SLAM_OFFLINE) + " " MRSLAM_SOURCE_DIR "/test/data/csail_head80.log --out " +
                              base + "/log --params " + params + " --seed 3 --quiet";
  ASSERT_EQ(std::system(log_cmd.c_str()), 0) << log_cmd;
  const auto log = readTrajectory(base + "/log/trajectory.txt");
  ASSERT_EQ(log.size(), 80u);
  // Same scans (stamps) and, up to float rounding of the bag's ranges and quaternions, the same
  // filter run: poses agree closely. The comparison stops short of 80 so that it also holds
  // with --placement smooth, whose last scans see the next update in the bag but not in the
  // 80-scan log.
  double worst = 0.0;
  for (size_t i = 0; i < 70; ++i) {
    EXPECT_NEAR(bag[i][0], log[i][0], 1e-3) << i;
    worst = std::max(worst, std::hypot(bag[i][1] - log[i][1], bag[i][2] - log[i][2]));
  }
  EXPECT_LT(worst, 0.01);

  // Same seed, same output; a topic that is not in the bag is a clear error.
  const std::string first = slurp(base + "/bag/trajectory.txt");
  ASSERT_EQ(std::system(bag_cmd.c_str()), 0);
  EXPECT_EQ(slurp(base + "/bag/trajectory.txt"), first);
  const std::string bad = bag_cmd + " --scan-topic /no_such_topic > /dev/null 2>&1";
  EXPECT_NE(std::system(bad.c_str()), 0);

  // Progress of a bag counts its scan messages (to a file: whole lines, the last one at 100 %)
  const std::string progress_cmd = std::string(MRSLAM_SLAM_OFFLINE) + " " MRSLAM_SOURCE_DIR "/test/data/csail_200.bag --out " +
                                   base + "/bag2 --params " + params + " --seed 3 2> " + base + ".err";
  ASSERT_EQ(std::system(progress_cmd.c_str()), 0) << progress_cmd;
  const std::string err = slurp(base + ".err");
  EXPECT_NE(err.find("[slam_offline] scans 20/200 (10%)"), std::string::npos) << err;
  EXPECT_NE(err.find("[slam_offline] scans 200/200 (100%)"), std::string::npos) << err;
}

TEST(SlamOffline, BadArgumentsFail) {
  EXPECT_NE(std::system(MRSLAM_SLAM_OFFLINE " > /dev/null 2>&1"), 0);
  const std::string cmd = std::string(MRSLAM_SLAM_OFFLINE) + " /nonexistent.log --out " + ::testing::TempDir() +
                          "/mrslam_slam_offline_bad > /dev/null 2>&1";
  EXPECT_NE(std::system(cmd.c_str()), 0);
}

// Run slam_offline with args; (exit status, stderr).
static std::pair<int, std::string> RunOffline(const std::string& args) {
  const std::string err = ::testing::TempDir() + "/mrslam_slam_offline_args.err";
  const std::string cmd = std::string(MRSLAM_SLAM_OFFLINE) + " " + args + " > /dev/null 2> " + err;
  const int rc = std::system(cmd.c_str());
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, slurp(err)};
}

TEST(SlamOffline, SaysWhichArgumentIsMissingOrMalformed) {
  const std::string out = " --out " + ::testing::TempDir() + "/mrslam_slam_offline_args";
  auto r = RunOffline("some.log");
  EXPECT_EQ(r.first, 2);
  EXPECT_NE(r.second.find("--out DIR is required"), std::string::npos) << r.second;
  r = RunOffline(out);
  EXPECT_EQ(r.first, 2);
  EXPECT_NE(r.second.find("no LOG given"), std::string::npos) << r.second;
  r = RunOffline("");
  EXPECT_NE(r.second.find("no LOG given"), std::string::npos) << r.second;
  EXPECT_NE(r.second.find("--out DIR is required"), std::string::npos) << r.second;
  for (const char* bad : {"--seed abc", "--seed 3x", "--seed -1", "--seed +3", "--seed 18446744073709551616",
                          "--threads 0", "--threads -2", "--threads two", "--threads 65"}) {
    r = RunOffline(std::string("some.log") + out + " " + bad);
    EXPECT_EQ(r.first, 2) << bad;
    const std::string opt = std::string(bad).substr(0, std::string(bad).find(' '));
    EXPECT_NE(r.second.find("slam_offline: " + opt + " must be an integer"), std::string::npos) << r.second;
  }
}

// A synthetic CARMEN log whose scans carry stale odometry: the robot software stored the last
// ODOM message received before each scan, and the messages arrive 0.1 s after the pose they hold
// (logger clock). The odometry has no drift, so the filter's corrected poses stay close to the
// truth. slam_offline's default (--placement-odometry auto) must find the messages at +0.1 s and
// place the scans between updates closer to the truth than the scans' own odometry does.
TEST(SlamOffline, PlacesScansWithTheLogsOdometryMessagesWhenTheScansOwnIsStale) {
  const std::string base = ::testing::TempDir() + "/mrslam_slam_offline_stale";
  const std::string log = base + ".log";
  std::vector<mrslam::Pose2> truth;  // per scan
  {
    const auto world = mrslam_test::room();
    std::ofstream f(log);
    f.precision(10);
    // A circle of radius 2 around (-1, -0.5) at 0.1-0.7 m/s, integrated in 5 ms steps; odometry
    // messages at 10 Hz, scans at 5 Hz between them.
    mrslam::Pose2 p(-1.0, -2.5, 0.0), last_received = p;
    std::vector<std::pair<double, mrslam::Pose2>> in_flight;  // (logged at, pose)
    const double dt = 0.005, lag = 0.1;
    int k = 0;
    for (double s = 0.0; s < 70.0; s += dt, ++k) {
      if (k % 20 == 0) in_flight.push_back({s + lag, p});
      while (!in_flight.empty() && in_flight.front().first <= s + 1e-9) {
        const auto& m = in_flight.front();
        f << "ODOM " << m.second.x << " " << m.second.y << " " << m.second.theta << " 0 0 0 " << 1000.0 + m.first
          << " host " << m.first << "\n";
        last_received = m.second;
        in_flight.erase(in_flight.begin());
      }
      if (k % 40 == 7) {
        const mrslam::LaserScan scan = mrslam_test::scanAt(world, p, s, 181);
        f << "FLASER 181";
        for (float r : scan.ranges) f << " " << (std::isfinite(r) ? r : 50.0f);
        const mrslam::Pose2& o = last_received;
        f << " " << o.x << " " << o.y << " " << o.theta << " " << o.x << " " << o.y << " " << o.theta << " "
          << 1000.0 + s << " host " << s << "\n";
        truth.push_back(p);
      }
      const double v = 0.4 + 0.3 * std::sin(0.7 * s);
      p = p.oplus(mrslam::Pose2(v * dt, 0.0, v * dt / 2.0));
    }
  }
  const std::string params = base + ".yaml";
  std::ofstream(params) << "particles: 8\nxmin: -20\nymin: -20\nxmax: 20\nymax: 20\n";
  double err[2];
  for (int mode = 0; mode < 2; ++mode) {
    const std::string out = base + (mode ? "/scans" : "/auto");
    const std::string cmd = std::string(MRSLAM_SLAM_OFFLINE) + " " + log + " --out " + out + " --params " + params +
                            " --seed 1 --quiet" + (mode ? " --placement-odometry scans" : "");
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
    const std::string stats = slurp(out + "/stats.json");
    const auto at = stats.find("\"placement_odometry\": {\"source\": \"");
    ASSERT_NE(at, std::string::npos) << stats;
    if (mode == 0) {
      EXPECT_EQ(at, stats.find("\"placement_odometry\": {\"source\": \"odom_messages\"")) << stats.substr(at, 200);
      EXPECT_NE(stats.find("\"clock\": \"logger\""), std::string::npos);
      const auto lat = stats.find("\"latency_s\": ", at);
      ASSERT_NE(lat, std::string::npos);
      EXPECT_NEAR(std::stod(stats.substr(lat + 13)), 0.1, 0.021);
    } else {
      EXPECT_EQ(at, stats.find("\"placement_odometry\": {\"source\": \"scans\"")) << stats.substr(at, 200);
    }
    const auto tr = readTrajectory(out + "/trajectory.txt");
    ASSERT_EQ(tr.size(), truth.size());
    // Relative motion from one scan to the next (the metric of evaluate_relations on consecutive
    // scans): stale odometry errs where the speed changes.
    double sum = 0.0;
    for (size_t i = 1; i < tr.size(); ++i) {
      const mrslam::Pose2 e = mrslam::Pose2(tr[i][1], tr[i][2], tr[i][3]).ominus(mrslam::Pose2(tr[i - 1][1], tr[i - 1][2], tr[i - 1][3]));
      const mrslam::Pose2 t = truth[i].ominus(truth[i - 1]);
      sum += std::hypot(e.x - t.x, e.y - t.y);
    }
    err[mode] = sum / (tr.size() - 1);
  }
  EXPECT_LT(err[0], 0.6 * err[1]) << "auto " << err[0] << " m, scans' own " << err[1] << " m";
}

namespace {
// Exit status of a std::system() call (-1 if it did not exit normally).
int exitStatus(int status) { return WIFEXITED(status) ? WEXITSTATUS(status) : -1; }

// A map_server map as slam_offline writes it: the PGM's pixels (top row first) and the YAML's
// resolution and origin.
struct PgmMap {
  int width = 0, height = 0;
  double resolution = 0.0, origin_x = 0.0, origin_y = 0.0;
  std::vector<unsigned char> pixels;
  // The pixel of the cell containing world point (x, y); -1 outside the map.
  int at(double x, double y) const {
    const int c = static_cast<int>(std::floor((x - origin_x) / resolution));
    const int r = static_cast<int>(std::floor((y - origin_y) / resolution));
    if (c < 0 || r < 0 || c >= width || r >= height) return -1;
    return pixels[static_cast<size_t>(height - 1 - r) * width + c];
  }
};

PgmMap readMap(const std::string& dir) {
  PgmMap m;
  const std::string pgm = slurp(dir + "/map.pgm");
  std::istringstream hdr(pgm);
  std::string magic, tok, line;
  int maxv = 0;
  hdr >> magic;
  while (hdr >> tok && tok[0] == '#') std::getline(hdr, line);
  m.width = std::stoi(tok);
  hdr >> m.height >> maxv;
  hdr.get();
  const size_t start = static_cast<size_t>(hdr.tellg());
  m.pixels.assign(pgm.begin() + start, pgm.end());
  const std::string yaml = slurp(dir + "/map.yaml");
  const auto res = yaml.find("resolution: ");
  const auto org = yaml.find("origin: [");
  if (res != std::string::npos) m.resolution = std::stod(yaml.substr(res + 12));
  if (org != std::string::npos) std::sscanf(yaml.c_str() + org + 9, "%lf, %lf", &m.origin_x, &m.origin_y);
  return m;
}

std::string csailCommand(const std::string& out, const std::string& params, const std::string& extra = "") {
  return std::string(MRSLAM_SLAM_OFFLINE) + " " MRSLAM_SOURCE_DIR "/test/data/csail_head80.log --out " + out +
         " --params " + params + " --seed 3 --quiet" + extra;
}
}  // namespace

// An input with no laser scan (a text file, a log of odometry only) is an error: exit 2, a message
// naming what is missing, and no (blank) map, nor an earlier run's files left in the directory.
TEST(SlamOffline, NoUsableScansIsAnError) {
  const std::string base = ::testing::TempDir() + "/mrslam_slam_offline_noscans";
  const std::string odom_only = base + "_odom.log";
  std::ofstream(odom_only) << "ODOM 0 0 0 0 0 0 1.0 host 1.0\nODOM 0.1 0 0 0 0 0 1.1 host 1.1\n";
  for (const std::string& input : {std::string(MRSLAM_SOURCE_DIR "/README.md"), odom_only}) {
    const std::string out = base + "/out";
    // an earlier run's results in the same directory must not pass for this run's
    ASSERT_EQ(std::system(("mkdir -p " + out).c_str()), 0);
    for (const char* name : {"map.pgm", "map.yaml", "stats.json", "trajectory.txt", "updates.tsv"})
      std::ofstream(out + "/" + name) << "earlier run\n";
    const std::string err = base + ".err";
    const std::string cmd = std::string(MRSLAM_SLAM_OFFLINE) + " " + input + " --out " + out + " 2> " + err;
    EXPECT_EQ(exitStatus(std::system(cmd.c_str())), 2) << cmd;
    const std::string text = slurp(err);
    EXPECT_NE(text.find("has no usable laser scan: no FLASER or ROBOTLASER1 line"), std::string::npos) << text;
    EXPECT_NE(text.find("no map written"), std::string::npos) << text;
    for (const char* name : {"map.pgm", "map.yaml", "stats.json", "trajectory.txt", "updates.tsv"})
      EXPECT_FALSE(std::ifstream(out + "/" + name).good()) << input << ": " << name;
  }
}

// The map is cropped to the known cells plus 10 cells by default; --full-map keeps the whole
// extent. Either way every cell sits at the same world coordinates.
TEST(SlamOffline, CropsTheMapToTheKnownCellsAtTheSameWorldCoordinates) {
  const std::string base = ::testing::TempDir() + "/mrslam_slam_offline_crop";
  const std::string params = base + ".yaml";
  std::ofstream(params) << "particles: 8\nxmin: -20\nymin: -20\nxmax: 20\nymax: 20\n";
  ASSERT_EQ(std::system(csailCommand(base + "/crop", params).c_str()), 0);
  ASSERT_EQ(std::system(csailCommand(base + "/full", params, " --full-map").c_str()), 0);
  const PgmMap crop = readMap(base + "/crop"), full = readMap(base + "/full");
  ASSERT_EQ(full.width, 800);  // 40 m at 0.05 m
  ASSERT_EQ(full.height, 800);
  ASSERT_EQ(crop.pixels.size(), static_cast<size_t>(crop.width) * crop.height);
  ASSERT_EQ(full.pixels.size(), static_cast<size_t>(full.width) * full.height);
  EXPECT_LT(crop.width, full.width);
  EXPECT_LT(crop.height, full.height);
  EXPECT_DOUBLE_EQ(crop.resolution, full.resolution);
  EXPECT_NE(slurp(base + "/crop/stats.json").find("\"cropped\": true, \"full_extent\": [800, 800]"), std::string::npos);
  EXPECT_NE(slurp(base + "/full/stats.json").find("\"cropped\": false"), std::string::npos);
  // slam_node's crop_map: false in the params file is --full-map; not an ignored key then
  const std::string uncropped = base + "_nocrop.yaml";
  std::ofstream(uncropped) << "particles: 8\nxmin: -20\nymin: -20\nxmax: 20\nymax: 20\ncrop_map: false\n";
  ASSERT_EQ(std::system(csailCommand(base + "/nocrop", uncropped).c_str()), 0);
  EXPECT_EQ(readMap(base + "/nocrop").width, 800);
  EXPECT_EQ(slurp(base + "/nocrop/stats.json").find("ignored_params"), std::string::npos);
  std::ofstream(uncropped) << "particles: 8\ncrop_map: maybe\n";
  EXPECT_NE(std::system((csailCommand(base + "/badcrop", uncropped) + " 2> /dev/null").c_str()), 0);
  // Every cell of the cropped map is the full map's cell at the same world point (cell centres).
  long known = 0;
  int min_c = crop.width, max_c = -1, min_r = crop.height, max_r = -1;
  for (int r = 0; r < crop.height; ++r)
    for (int c = 0; c < crop.width; ++c) {
      const double x = crop.origin_x + (c + 0.5) * crop.resolution, y = crop.origin_y + (r + 0.5) * crop.resolution;
      const int v = crop.pixels[static_cast<size_t>(crop.height - 1 - r) * crop.width + c];
      ASSERT_EQ(v, full.at(x, y)) << "cell " << c << ", " << r << " at " << x << ", " << y;
      if (v != 205) {
        ++known;
        min_c = std::min(min_c, c);
        max_c = std::max(max_c, c);
        min_r = std::min(min_r, r);
        max_r = std::max(max_r, r);
      }
    }
  // ... it holds every known cell of the full map, with the 10-cell margin around them.
  long known_full = 0;
  for (unsigned char v : full.pixels) known_full += v != 205;
  EXPECT_GT(known, 10000);
  EXPECT_EQ(known, known_full);
  EXPECT_EQ(min_c, 10);
  EXPECT_EQ(min_r, 10);
  EXPECT_EQ(max_c, crop.width - 11);
  EXPECT_EQ(max_r, crop.height - 11);
}

// A mistyped key in --params is warned about on stderr (even with --quiet), with the closest valid
// key; slam_node's own keys are not warned about.
TEST(SlamOffline, WarnsOfMistypedParameters) {
  const std::string base = ::testing::TempDir() + "/mrslam_slam_offline_typo";
  const std::string params = base + ".yaml";
  std::ofstream(params) << "particles: 8\nxmin: -20\nymin: -20\nxmax: 20\nymax: 20\npartcles: 3\nmax_urange: 30\n"
                           "map_update_interval: 5.0\nbase_frame: base_link\nfrobnicate: 1\n";
  const std::string err = base + ".err";
  ASSERT_EQ(std::system((csailCommand(base + "/out", params) + " 2> " + err).c_str()), 0);
  const std::string text = slurp(err);
  EXPECT_NE(text.find("unknown parameter 'partcles' ignored (did you mean 'particles'?)"), std::string::npos) << text;
  EXPECT_NE(text.find("unknown parameter 'max_urange' ignored (did you mean 'maxUrange'?)"), std::string::npos) << text;
  EXPECT_NE(text.find("unknown parameter 'frobnicate' ignored (not a slam_offline or slam_node parameter)"),
            std::string::npos)
      << text;
  EXPECT_EQ(text.find("map_update_interval"), std::string::npos) << text;
  EXPECT_EQ(text.find("base_frame"), std::string::npos) << text;
  const std::string stats = slurp(base + "/out/stats.json");
  EXPECT_NE(stats.find("did you mean 'particles'?"), std::string::npos);
  EXPECT_NE(stats.find("\"ignored_params\": [\"base_frame\", \"frobnicate\", \"map_update_interval\", \"max_urange\", "
                       "\"partcles\"]"),
            std::string::npos)
      << stats;
  EXPECT_NE(stats.find("\"particles\": 8"), std::string::npos);
}

// Progress to a file (not a terminal): whole lines, with the scans done out of the input's total,
// the last filter update's score (never a 0 of a scan that was not an update), and the next
// message on a line of its own.
TEST(SlamOffline, ProgressToAFileIsWholeLines) {
  const std::string base = ::testing::TempDir() + "/mrslam_slam_offline_progress";
  const std::string params = base + ".yaml";
  std::ofstream(params) << "particles: 8\nxmin: -20\nymin: -20\nxmax: 20\nymax: 20\n";
  const std::string err = base + ".err";
  const std::string cmd = std::string(MRSLAM_SLAM_OFFLINE) + " " MRSLAM_SOURCE_DIR "/test/data/csail_head80.log --out " +
                          base + "/out --params " + params + " --seed 3 2> " + err;
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  const std::string text = slurp(err);
  EXPECT_EQ(text.find('\r'), std::string::npos) << text;
  EXPECT_NE(text.find("[slam_offline] scans 80/80 (100%)"), std::string::npos) << text;
  EXPECT_NE(text.find("[slam_offline] scans 8/80 (10%)"), std::string::npos) << text;
  std::istringstream lines(text);
  std::string line;
  int progress_lines = 0;
  while (std::getline(lines, line)) {
    const auto at = line.find("[slam_offline] scans ");
    if (at == std::string::npos) continue;
    EXPECT_EQ(at, 0u) << "a progress line shares its line: " << line;
    if (line.find(" updates 0 ") == std::string::npos) {
      EXPECT_EQ(line.find(" score 0.00 "), std::string::npos) << line;
    }
    ++progress_lines;
  }
  EXPECT_GE(progress_lines, 10) << text;
  EXPECT_LE(progress_lines, 11) << text;
}

// Progress on a terminal (script(1) gives it one): one line rewritten in place, each rewrite cut
// to the width and clearing the rest of the old line, ended before the next message.
TEST(SlamOffline, ProgressOnATerminalIsOneLineRewritten) {
  // script(1) runs its command with $SHELL: /bin/sh here; skipped where it cannot make a pty
  if (std::system("SHELL=/bin/sh script -qec true /dev/null < /dev/null > /dev/null 2>&1") != 0)
    GTEST_SKIP() << "script(1) missing or without a pseudo-terminal";
  const std::string base = ::testing::TempDir() + "/mrslam_slam_offline_tty";
  const std::string params = base + ".yaml";
  std::ofstream(params) << "particles: 8\nxmin: -20\nymin: -20\nxmax: 20\nymax: 20\n";
  const std::string inner = std::string(MRSLAM_SLAM_OFFLINE) + " " MRSLAM_SOURCE_DIR "/test/data/csail_head80.log --out " +
                            base + "/out --params " + params + " --seed 3";
  const std::string cmd = "SHELL=/bin/sh script -qec '" + inner + "' " + base + ".tty > /dev/null 2>&1 < /dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  const std::string text = slurp(base + ".tty");
  const auto first = text.find("\rslam_offline: ");
  ASSERT_NE(first, std::string::npos) << text;
  EXPECT_NE(text.find("slam_offline: 80/80 100%"), std::string::npos) << text;
  size_t rewrites = 0;
  for (size_t at = first; at != std::string::npos; at = text.find("\rslam_offline: ", at + 1)) {
    const auto end = text.find("\033[K", at);
    ASSERT_NE(end, std::string::npos) << text.substr(at, 120);
    EXPECT_LT(end - at, 81u) << text.substr(at, end - at);
    ++rewrites;
  }
  EXPECT_GE(rewrites, 1u);
  // the message after the progress starts on a line of its own
  const auto summary = text.find("[slam_offline] 80 scans");
  ASSERT_NE(summary, std::string::npos) << text;
  EXPECT_TRUE(text[summary - 1] == '\n') << text.substr(summary - 20, 40);
}
