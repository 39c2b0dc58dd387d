// slam_offline: runs the mrslam RBPF on a CARMEN log or a ROS bag as fast as possible, without a
// roscore.
//   slam_offline LOG --out DIR [--params FILE] [--seed N] [--threads N] [--placement MODE]
//                [--scan-topic T] [--odom-topic T] [--full-map] [--quiet]
// Writes DIR/trajectory.txt, DIR/map.pgm, DIR/map.yaml, DIR/stats.json and DIR/updates.tsv; exits 2
// (and writes no map) when the input has no usable laser scan.
#include <sys/ioctl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <functional>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <unordered_map>
#include <vector>

#include "mrslam/core/carmen_log.h"
#include "mrslam/core/options.h"
#include "mrslam/core/rbpf_slam.h"
#include "mrslam/core/scan_matcher.h"
#include "mrslam/core/odometry_source.h"
#include "mrslam/core/scan_placement.h"
#include "mrslam/core/thread_pool.h"
#include "mrslam/core/track_monitor.h"
#ifdef MRSLAM_WITH_ROSBAG
#include <ros/package.h>

#include "mrslam/ros/bag_source.h"
#endif

namespace {

using mrslam::Pose2;

struct ScanEntry {
  double stamp;
  Pose2 odom;
  uint64_t seq;
  double logger_stamp;  // CARMEN logger_timestamp (NaN: none)
};

// Peak resident set size of this process [MB]: VmHWM of /proc/self/status. getrusage's ru_maxrss
// is not used first because Linux carries the pre-exec image's high-water mark into it: run from a
// 1 GB Python bench (vfork + exec), slam_offline reported 1144 MB for a 105 MB run.
double peakRssMb() {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.compare(0, 6, "VmHWM:") == 0) {
      const double kb = std::atof(line.c_str() + 6);
      if (kb > 0.0) return kb / 1024.0;
    }
  struct rusage ru;
  getrusage(RUSAGE_SELF, &ru);
  return ru.ru_maxrss / 1024.0;
}

// Cells kept around the known ones when the map is cropped (slam_node's crop_map uses the same).
constexpr int kCropMargin = 10;

void usage() {
  std::cerr
      << "usage: slam_offline LOG --out DIR [--params FILE] [--seed N] [--threads N] [--placement MODE] [--placement-odometry auto|scans]\n"
         "                    [--scan-topic T] [--odom-topic T] [--full-map] [--quiet]\n"
         "  LOG: CARMEN log (FLASER, ROBOTLASER1, ODOM), plain, .gz or .bz2"
#ifdef MRSLAM_WITH_ROSBAG
         "; or a ROS bag (LaserScan topic + odometry from tf\n"
         "       odom_frame -> base_frame, else from a nav_msgs/Odometry topic)"
#endif
         "\n"
         "  --params: flat YAML of slam_gmapping parameter names (default: the package's config/slam.yaml)\n"
         "  --placement: pose of the scans between filter updates in trajectory.txt:\n"
         "      forward   odometry from the last corrected pose (default; calibrated with\n"
         "                calibrate_odometry by what the filter had learnt at that update)\n"
         "      smooth    odometry from the corrected poses before and after, blended by the motion\n"
         "                model's accumulated variance (offline smoothing)\n"
         "      localize  smooth, then each scan matched against the final map of the best particle\n"
         "  --placement-odometry: auto (default): with calibrate_odometry, place them with the log's ODOM\n"
         "      messages interpolated at the scan stamps (plus the latency that fits best) when these\n"
         "      predict the filter's corrected updates clearly better than the scans' own odometry;\n"
         "      scans: always the scans' own\n"
         "  --scan-topic, --odom-topic: bag topics (default: the bag's only LaserScan / Odometry topic)\n"
         "  --full-map: write the map's whole extent (xmin..xmax, ymin..ymax and what it grew by); default:\n"
         "      the known cells plus a margin of " << kCropMargin << " cells (as slam_node's crop_map), same world coordinates;\n"
         "      crop_map: false in the params file does the same\n";
}

// Keys slam_node reads from the same parameter file beside SlamOptions (config/slam.yaml has some):
// slam_offline ignores them (odom_frame, base_frame: bag input) without a warning.
const char* const kNodeParams[] = {"base_frame",      "odom_frame",     "map_frame",   "map_update_interval",
                                   "transform_publish_period", "tf_delay", "throttle_scans", "crop_map",
                                   "odom_gap_max",    "scan_queue_size"};

bool isNodeParam(const std::string& key) {
  for (const char* k : kNodeParams)
    if (key == k) return true;
  return false;
}

// A SlamOptions key (SlamOptions::set knows it: every member accepts "0") or a slam_node one.
bool isKnownParam(const std::string& key) {
  mrslam::SlamOptions probe;
  return probe.set(key, "0") || isNodeParam(key);
}

// The valid parameter key closest to a mistyped one, or "": the same key in camelCase, snake_case
// or lower case (maxUrange for max_urange), else one edit away from one of these (a character
// missing, extra, replaced, or two swapped: particles for partcles). SlamOptions keeps its keys to
// itself, so the candidates are asked of SlamOptions::set.
std::string closestParam(const std::string& key) {
  if (key.empty()) return "";
  std::string camel, snake, lower;
  for (size_t i = 0; i < key.size(); ++i) {
    if (key[i] == '_' && i > 0 && i + 1 < key.size())
      camel += static_cast<char>(std::toupper(static_cast<unsigned char>(key[++i])));
    else
      camel += key[i];
  }
  for (size_t i = 0; i < key.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(key[i]);
    if (std::isupper(c) && i > 0) snake += '_';
    snake += static_cast<char>(std::tolower(c));
    lower += static_cast<char>(std::tolower(c));
  }
  const std::vector<std::string> spellings = {key, camel, snake, lower};
  std::set<std::string> found;
  for (const auto& s : spellings)
    if (s != key && isKnownParam(s)) found.insert(s);
  if (!found.empty()) return *found.begin();
  static const std::string chars = "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_";
  auto consider = [&](const std::string& v) {
    if (v != key && isKnownParam(v)) found.insert(v);
  };
  for (const auto& s : spellings) {
    for (size_t i = 0; i < s.size(); ++i) consider(s.substr(0, i) + s.substr(i + 1));  // one missing
    for (size_t i = 0; i + 1 < s.size(); ++i) {                                        // two swapped
      std::string v = s;
      std::swap(v[i], v[i + 1]);
      consider(v);
    }
    for (size_t i = 0; i <= s.size(); ++i)
      for (char c : chars) {
        consider(s.substr(0, i) + c + s.substr(i));  // one extra
        if (i < s.size()) {                          // one replaced
          std::string v = s;
          v[i] = c;
          consider(v);
        }
      }
  }
  return found.empty() ? "" : *found.begin();
}

// The package's config/slam.yaml: beside an installed binary (<prefix>/lib/mrslam ->
// <prefix>/share/mrslam), then where ROS_PACKAGE_PATH finds mrslam, then the source tree the binary
// was built from. Empty if none exists (the built-in defaults are the same values).
std::string defaultParamsFile() {
  std::vector<std::string> candidates;
  char exe[4096];
  const ssize_t n = ::readlink("/proc/self/exe", exe, sizeof(exe) - 1);
  if (n > 0) {
    exe[n] = 0;
    std::string dir(exe);
    dir = dir.substr(0, dir.rfind('/'));
    candidates.push_back(dir + "/../../share/mrslam/config/slam.yaml");
  }
#ifdef MRSLAM_WITH_ROSBAG
  if (std::getenv("ROS_PACKAGE_PATH")) {  // rospack complains on stderr without it
    const std::string pkg = ros::package::getPath("mrslam");
    if (!pkg.empty()) candidates.push_back(pkg + "/config/slam.yaml");
  }
#endif
#ifdef MRSLAM_DEFAULT_PARAMS
  candidates.push_back(MRSLAM_DEFAULT_PARAMS);
#endif
  for (const auto& c : candidates) {
    std::ifstream probe(c);
    if (probe) {
      char real[4096];
      return ::realpath(c.c_str(), real) ? std::string(real) : c;
    }
  }
  return "";
}

std::string jsonEscape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '"' || c == '\\') {
      o += '\\';
      o += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof(buf), "\\u%04x", c);
      o += buf;
    } else {
      o += c;
    }
  }
  return o;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double pos = q * (v.size() - 1);
  const size_t i = static_cast<size_t>(std::floor(pos));
  const size_t j = std::min(v.size() - 1, i + 1);
  return v[i] + (pos - i) * (v[j] - v[i]);
}

bool writeMap(const mrslam::OccupancyGrid& g, const std::string& dir) {
  std::ofstream pgm(dir + "/map.pgm", std::ios::binary);
  if (!pgm) return false;
  pgm << "P5\n# mrslam slam_offline\n" << g.width << " " << g.height << "\n255\n";
  std::vector<unsigned char> row(g.width);
  for (int y = g.height - 1; y >= 0; --y) {  // map_server: top row (max y) first
    for (int x = 0; x < g.width; ++x) {
      const int8_t v = g.at(x, y);
      row[x] = v < 0 ? 205 : (v >= 50 ? 0 : 254);
    }
    pgm.write(reinterpret_cast<const char*>(row.data()), row.size());
  }
  std::ofstream yaml(dir + "/map.yaml");
  if (!yaml) return false;
  char buf[512];
  std::snprintf(buf, sizeof(buf),
                "image: map.pgm\nmode: trinary\nresolution: %.6f\norigin: [%.6f, %.6f, 0.0]\nnegate: 0\n"
                "occupied_thresh: 0.65\nfree_thresh: 0.196\n",
                g.resolution, g.origin_x, g.origin_y);
  yaml << buf;
  return static_cast<bool>(pgm) && static_cast<bool>(yaml);
}

// The progress line on stderr: rewritten in place (\r, cut to the terminal's width) on a terminal
// at most twice a second; to a file or pipe one whole line per tenth of the scans (or per 30 s when
// the total is unknown), so a log keeps readable lines. Other messages call endLine() first.
class Progress {
 public:
  void start(size_t total, std::chrono::steady_clock::time_point t0) {
    total_ = total;
    t0_ = last_ = t0;
    tty_ = ::isatty(STDERR_FILENO) == 1;
  }
  void report(size_t scans, unsigned long long updates, double neff, double score, double last_ms, bool final) {
    const auto now = std::chrono::steady_clock::now();
    const double elapsed = std::chrono::duration<double>(now - t0_).count();
    if (final && !tty_ && printed_ && scans == reported_) return;  // that line was just printed
    if (!final) {
      if (tty_) {
        if (std::chrono::duration<double>(now - last_).count() < 0.5) return;
      } else if (total_ > 0) {
        if (scans * 10 / total_ == reported_ * 10 / total_) return;  // a line per tenth crossed
      } else if (std::chrono::duration<double>(now - last_).count() < 30.0) {
        return;
      }
    }
    last_ = now;
    reported_ = scans;
    printed_ = true;
    const bool known = total_ > 0;
    const double pct = known ? 100.0 * scans / total_ : 0.0;
    const bool more = !final && known && scans > 0 && scans < total_;
    const double left = more ? elapsed * (total_ - scans) / scans : 0.0;
    char line[256];
    if (tty_) {
      // one short line rewritten in place: cut to the terminal's width (a wrapped line cannot
      // be rewritten), the rest of the old line cleared
      int n = known ? std::snprintf(line, sizeof(line), "slam_offline: %zu/%zu %.0f%%", scans, total_, pct)
                    : std::snprintf(line, sizeof(line), "slam_offline: %zu", scans);
      n += std::snprintf(line + n, sizeof(line) - n, " upd %llu neff %.1f score %.2f %.0f ms %.0f s", updates, neff,
                         score, last_ms, elapsed);
      if (more) std::snprintf(line + n, sizeof(line) - n, " eta %.0f s", left);
      std::string text(line);
      struct winsize ws {};
      const size_t width = ::ioctl(STDERR_FILENO, TIOCGWINSZ, &ws) == 0 && ws.ws_col > 1 ? ws.ws_col - 1 : 79;
      if (text.size() > width) text.resize(width);
      std::fprintf(stderr, "\r%s\033[K", text.c_str());
      std::fflush(stderr);
    } else {
      int n = known ? std::snprintf(line, sizeof(line), "[slam_offline] scans %zu/%zu (%.0f%%)", scans, total_, pct)
                    : std::snprintf(line, sizeof(line), "[slam_offline] scans %zu", scans);
      n += std::snprintf(line + n, sizeof(line) - n, "  updates %llu  neff %.1f  score %.2f  %.1f ms  (%.0f s", updates,
                         neff, score, last_ms, elapsed);
      if (more) n += std::snprintf(line + n, sizeof(line) - n, ", %.0f s left", left);
      std::fprintf(stderr, "%s)\n", line);
    }
    open_ = tty_;
  }
  /** Ends an open in-place line, so that the next message starts on its own line. */
  void endLine() {
    if (open_) std::fputc('\n', stderr);
    open_ = false;
  }

 private:
  size_t total_ = 0, reported_ = 0;
  std::chrono::steady_clock::time_point t0_, last_;
  bool tty_ = false, open_ = false, printed_ = false;
};

}  // namespace

int main(int argc, char** argv) {
  std::string log_path, out_dir, params_path, scan_topic, odom_topic, placement_name = "forward";
  std::string placement_odometry = "auto";
  bool have_seed = false, quiet = false, full_map = false;
  uint64_t seed = 0;
  int threads = -1;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](const char* name) -> std::string {
      if (i + 1 >= argc) {
        std::cerr << "slam_offline: " << name << " needs a value\n";
        std::exit(2);
      }
      return argv[++i];
    };
    // a whole non-negative decimal integer up to hi, or exit 2 naming the option
    // ("--seed abc" is not 0, "--seed -1" not 2^64 - 1)
    auto integer = [&](const char* name, unsigned long long lo, unsigned long long hi) -> unsigned long long {
      const std::string v = value(name);
      char* end = nullptr;
      errno = 0;
      const unsigned long long n = std::strtoull(v.c_str(), &end, 10);
      if (v.empty() || !std::isdigit(static_cast<unsigned char>(v[0])) || *end != '\0' || errno == ERANGE ||
          n < lo || n > hi) {
        std::cerr << "slam_offline: " << name << " must be an integer from " << lo << " to " << hi << ", not '"
                  << v << "'\n";
        std::exit(2);
      }
      return n;
    };
    if (a == "--out") {
      out_dir = value("--out");
    } else if (a == "--params") {
      params_path = value("--params");
    } else if (a == "--seed") {
      seed = integer("--seed", 0, std::numeric_limits<uint64_t>::max());
      have_seed = true;
    } else if (a == "--threads") {
      threads = static_cast<int>(integer("--threads", 1, mrslam::SlamOptions::kMaxThreads));
    } else if (a == "--placement") {
      placement_name = value("--placement");
    } else if (a == "--placement-odometry") {
      placement_odometry = value("--placement-odometry");
    } else if (a == "--scan-topic") {
      scan_topic = value("--scan-topic");
    } else if (a == "--odom-topic") {
      odom_topic = value("--odom-topic");
    } else if (a == "--quiet") {
      quiet = true;
    } else if (a == "--full-map") {
      full_map = true;
    } else if (a == "-h" || a == "--help") {
      usage();
      return 0;
    } else if (!a.empty() && a[0] == '-') {
      std::cerr << "slam_offline: unknown option " << a << "\n";
      usage();
      return 2;
    } else if (log_path.empty()) {
      log_path = a;
    } else {
      std::cerr << "slam_offline: more than one LOG given\n";
      return 2;
    }
  }
  if (log_path.empty() || out_dir.empty()) {
    if (log_path.empty()) std::cerr << "slam_offline: no LOG given\n";
    if (out_dir.empty())
      std::cerr << "slam_offline: --out DIR is required (the map, trajectory and run summary are written to DIR)\n";
    usage();
    return 2;
  }

  if (placement_name != "forward" && placement_name != "smooth" && placement_name != "localize") {
    std::cerr << "slam_offline: --placement must be forward, smooth or localize, not " << placement_name << "\n";
    return 2;
  }
  if (placement_odometry != "auto" && placement_odometry != "scans") {
    std::cerr << "slam_offline: --placement-odometry must be auto or scans, not " << placement_odometry << "\n";
    return 2;
  }
  const bool localize = placement_name == "localize";
  mrslam::SlamOptions opt;
  std::map<std::string, std::string> unknown;
  if (params_path.empty()) {
    params_path = defaultParamsFile();
    if (params_path.empty() && !quiet)
      std::cerr << "[slam_offline] config/slam.yaml of the mrslam package not found: built-in defaults\n";
  }
  try {
    if (!params_path.empty()) mrslam::loadOptionsFile(params_path, &opt, &unknown);
  } catch (const std::exception& e) {
    std::cerr << "slam_offline: " << e.what() << "\n";
    return 2;
  }
  if (have_seed) opt.seed = seed;
  if (threads > 0) opt.threads = threads;
  // slam_node's crop_map: false in the params file means the whole extent here too (--full-map)
  const auto crop = unknown.find("crop_map");
  if (crop != unknown.end()) {
    bool cropped = true;
    if (!mrslam::parseBool(crop->second, &cropped)) {
      std::cerr << "slam_offline: bad parameter: crop_map: " << crop->second << " (true or false)\n";
      return 2;
    }
    if (!cropped) full_map = true;
    unknown.erase(crop);
  }
  const auto errors = opt.validate();
  if (!errors.empty()) {
    for (const auto& e : errors) std::cerr << "slam_offline: bad parameter: " << e << "\n";
    return 2;
  }
  for (size_t pos = 1; pos <= out_dir.size(); ++pos)  // mkdir -p
    if (pos == out_dir.size() || out_dir[pos] == '/') ::mkdir(out_dir.substr(0, pos).c_str(), 0755);
  struct stat st;
  if (::stat(out_dir.c_str(), &st) != 0 || !S_ISDIR(st.st_mode)) {
    std::cerr << "slam_offline: cannot create output directory " << out_dir << "\n";
    return 2;
  }

  // Warnings are grouped by their text with numbers masked; the first example is kept.
  std::map<std::string, std::pair<std::string, long>> warnings;
  Progress progress;
  auto warn = [&](const std::string& msg) {
    std::string key;
    for (char c : msg) {
      const bool digit = (c >= '0' && c <= '9') || c == '.';
      if (!digit) key += c;
      else if (key.empty() || key.back() != '#') key += '#';
    }
    auto& w = warnings[key];
    if (w.second++ == 0) {
      w.first = msg;
      progress.endLine();
      if (!quiet) std::cerr << "[slam_offline] warning: " << msg << "\n";
    }
  };
  // A key that is neither a SlamOptions member nor one of slam_node's is most likely mistyped: it
  // would silently leave its option at the default. Warned about even with --quiet.
  for (const auto& kv : unknown) {
    if (isNodeParam(kv.first)) continue;
    const std::string near = closestParam(kv.first);
    const std::string msg = params_path + ": unknown parameter '" + kv.first + "' ignored" +
                            (near.empty() ? std::string(" (not a slam_offline or slam_node parameter)")
                                          : " (did you mean '" + near + "'?)");
    if (quiet) std::cerr << "[slam_offline] warning: " << msg << "\n";
    warn(msg);
  }
  mrslam::RbpfSlam slam(opt);
  slam.setLogCallback([&](mrslam::LogLevel level, const std::string& msg) {
    if (level >= mrslam::LogLevel::kWarn) warn(msg);
  });

  const auto t0 = std::chrono::steady_clock::now();
  // Input: a ROS bag or a CARMEN log, both as a stream of CarmenRecords.
  std::function<bool(mrslam::CarmenRecord*)> next_record;
  std::function<long()> malformed = [] { return 0L; };
  std::string input_kind = "carmen";
  double inferred_range_max = 0.0;
  size_t total_scans = 0;  // laser scans in the input, for the progress line
  std::unique_ptr<mrslam::CarmenReader> reader;
#ifdef MRSLAM_WITH_ROSBAG
  std::unique_ptr<mrslam::BagScanSource> bag;
#endif
  try {
#ifdef MRSLAM_WITH_ROSBAG
    if (mrslam::isRosBag(log_path)) {
      mrslam::BagSourceOptions bo;
      bo.scan_topic = scan_topic;
      bo.odom_topic = odom_topic;
      if (unknown.count("odom_frame")) bo.odom_frame = unknown["odom_frame"];
      if (unknown.count("base_frame")) bo.base_frame = unknown["base_frame"];
      bag.reset(new mrslam::BagScanSource(log_path, bo));
      if (!quiet) std::cerr << "[slam_offline] " << bag->description() << "\n";
      total_scans = bag->scanMessages();
      input_kind = "rosbag";
      next_record = [&](mrslam::CarmenRecord* r) { return bag->next(r); };
    }
#endif
    if (!next_record) {
      if (!scan_topic.empty() || !odom_topic.empty()) {
        std::cerr << "slam_offline: --scan-topic/--odom-topic apply to ROS bags only\n";
        return 2;
      }
      // FLASER lines carry no range_max. CARMEN writes the sensor's maximum for "no return", so
      // a first pass takes the largest reading of the log as range_max (as a bag's LaserScan would
      // carry it); with maxRange unset, those readings are then ignored as in slam_gmapping.
      mrslam::CarmenReader pre(log_path);
      mrslam::CarmenRecord r0;
      while (pre.next(&r0)) {
        if (r0.type != mrslam::CarmenRecord::Type::kLaser) continue;
        ++total_scans;
        if (!(r0.scan.range_max > 0.0))
          for (float v : r0.scan.ranges)
            if (std::isfinite(v) && v > inferred_range_max) inferred_range_max = v;
      }
      reader.reset(new mrslam::CarmenReader(log_path));
      next_record = [&](mrslam::CarmenRecord* r) { return reader->next(r); };
      malformed = [&] { return reader->malformed(); };
    }
  } catch (const std::exception& e) {
    std::cerr << "slam_offline: " << e.what() << "\n";
    return 2;
  }

  mrslam::TrackMonitor monitor;
  mrslam::MapConflictMonitor conflicts;
  // One line per filter update, for plotting how the filter fared along the log.
  std::ofstream updates_tsv(out_dir + "/updates.tsv");
  updates_tsv << "scan\tstamp\tneff\tscore_ratio\tsupported_hits\tconflicting_hits\tconflict_ratio\tcrossing_beams"
                 "\tbeams\tresampled\twide_search_moved\n";
  std::vector<ScanEntry> scans;
  std::unordered_map<uint64_t, mrslam::OdometryCalibration> calibrations;  // after each update, by scan index
  std::vector<mrslam::LaserScan> kept_scans;  // --placement localize matches every scan again
  std::vector<double> ms_processed, score_ratios, neffs, conflict_ratios, crossing_shares;
  long wide_search_updates = 0;  // updates whose particles the wide search moved
  std::map<std::string, long> status_counts;
  long odom_records = 0;
  struct OdomMessage {
    double ipc_stamp, logger_stamp;
    Pose2 pose;
  };
  std::vector<OdomMessage> odom_messages;  // the log's ODOM lines
  bool laser_pose_set = false;
  Pose2 laser_offset;
  progress.start(total_scans, t0);
  double last_update_score = 0.0;  // the score ratio of the last filter update (other scans have none)
  double last_neff = 0.0;
  long non_monotonic = 0;
  double last_stamp = -std::numeric_limits<double>::infinity();
  mrslam::CarmenRecord rec;
  try {
    while (next_record(&rec)) {
      if (rec.type == mrslam::CarmenRecord::Type::kOdom) {
        ++odom_records;
        if (rec.odom.isFinite() && std::isfinite(rec.stamp)) odom_messages.push_back({rec.stamp, rec.logger_stamp, rec.odom});
        continue;
      }
      if (!laser_pose_set && rec.odom.isFinite() && rec.laser_pose.isFinite()) {
        laser_offset = rec.laser_pose.ominus(rec.odom);
        slam.setLaserPose(laser_offset);
        laser_pose_set = true;
      }
      if (!(rec.scan.range_max > 0.0)) rec.scan.range_max = inferred_range_max;
      // Logs are in recording order, but some ipc timestamps jitter backwards (Intel: 12% of
      // the scans). The file order is the truth for odometry, so the filter gets a clamped
      // stamp; trajectory.txt keeps the logged one for matching against relations.
      if (rec.scan.stamp < last_stamp) {
        ++non_monotonic;
        rec.scan.stamp = last_stamp;
      }
      last_stamp = rec.scan.stamp;
      const auto a = std::chrono::steady_clock::now();
      const mrslam::ScanResult r = slam.processScan(rec.scan, rec.odom);
      const auto b = std::chrono::steady_clock::now();
      scans.push_back({rec.stamp, rec.odom, static_cast<uint64_t>(scans.size()), rec.logger_stamp});
      if (localize) kept_scans.push_back(std::move(rec.scan));
      status_counts[mrslam::toString(r.status)]++;
      if (r.status == mrslam::ScanStatus::kUpdated) {
        ms_processed.push_back(std::chrono::duration<double, std::milli>(b - a).count());
        score_ratios.push_back(r.score_ratio);
        conflict_ratios.push_back(r.conflictRatio());
        crossing_shares.push_back(r.crossingShare());
        char line[200];
        std::snprintf(line, sizeof(line), "%zu\t%.6f\t%.3f\t%.4f\t%d\t%d\t%.4f\t%d\t%d\t%d\t%d\n", scans.size() - 1,
                      rec.stamp, r.neff, r.score_ratio, r.supported_hits, r.conflicting_hits, r.conflictRatio(),
                      r.crossing_beams, r.usedBeams(), r.resampled ? 1 : 0, r.wide_search_moved);
        updates_tsv << line;
        neffs.push_back(r.neff);
        if (r.wide_search_moved > 0) ++wide_search_updates;
        if (opt.calibrate_odometry) calibrations.emplace(scans.size() - 1, slam.odometryCalibration());
      }
      std::string message;
      if (conflicts.feed(r, &message, rec.stamp)) {
        std::ostringstream os;  // every episode is in stats.json; the first is echoed unless --quiet
        os << "map conflict at scan " << scans.size() - 1 << ": " << message;
        warn(os.str());
      }
      std::string reason;
      if (monitor.feed(r, opt.particles, &reason, rec.stamp)) {
        std::ostringstream os;
        os.precision(15);
        os << "lost track at scan " << scans.size() - 1 << " (t=" << rec.stamp << "): " << reason;
        warn(os.str());
        progress.endLine();
        std::cerr << "[slam_offline] WARNING: " << os.str() << "\n";  // every episode, even with --quiet
      } else if (monitor.justRecovered()) {
        std::ostringstream os;
        os.precision(15);
        os << "tracking again at scan " << scans.size() - 1 << " (t=" << rec.stamp << ")";
        progress.endLine();
        if (!quiet) std::cerr << "[slam_offline] " << os.str() << "\n";
      }
      if (r.status == mrslam::ScanStatus::kUpdated) last_update_score = r.score_ratio;
      last_neff = r.neff;
      if (!quiet) progress.report(scans.size(), slam.updates(), r.neff, last_update_score,
                                  ms_processed.empty() ? 0.0 : ms_processed.back(), false);
    }
    if (!quiet && !scans.empty())
      progress.report(scans.size(), slam.updates(), last_neff, last_update_score,
                      ms_processed.empty() ? 0.0 : ms_processed.back(), true);
    progress.endLine();
  } catch (const std::exception& e) {
    progress.endLine();
    std::cerr << "slam_offline: error reading " << log_path << ": " << e.what() << "\n";
    warn(std::string("log read error: ") + e.what());
  }
#ifdef MRSLAM_WITH_ROSBAG
  long scans_without_odometry = 0;
  if (bag) {
    scans_without_odometry = bag->skipped();
    for (const auto& note : bag->notes()) warn(note);
    if (scans_without_odometry > 0)
      warn(std::to_string(scans_without_odometry) + " scans skipped: no odometry at their stamp");
  }
#endif

  // No scan started the filter (none read, or every one rejected): there is no map to write, and a
  // blank one would look like a result.
  if (!slam.initialized()) {
    std::ostringstream os;
    os << "slam_offline: " << log_path << " has no usable laser scan: ";
    if (scans.empty()) {
      os << (input_kind == "rosbag" ? "no LaserScan message with odometry" : "no FLASER or ROBOTLASER1 line") << " ("
         << odom_records << " odometry records, " << malformed() << " malformed lines)";
    } else {
      os << "all " << scans.size() << " were rejected (";
      bool first_status = true;
      for (const auto& kv : status_counts) {
        os << (first_status ? "" : ", ") << kv.first << " " << kv.second;
        first_status = false;
      }
      os << ")";
    }
    os << "; no map written";
    progress.endLine();
    std::cerr << os.str() << "\n";
    updates_tsv.close();
    // nothing of an earlier run in the same directory may pass for this run's result
    for (const char* name : {"updates.tsv", "map.pgm", "map.yaml", "stats.json", "trajectory.txt"})
      std::remove((out_dir + "/" + name).c_str());
    return 2;
  }

  // Trajectory: the best particle's corrected poses at updates; the scans in between placed as
  // --placement says.
  std::unordered_map<uint64_t, Pose2> corrected;
  for (const auto& n : slam.bestTrajectory()) corrected[n.seq] = n.pose;
  std::vector<double> sig_t, sig_r;
  std::vector<Pose2> odoms;
  odoms.reserve(scans.size());
  for (const auto& e : scans) odoms.push_back(e.odom);
  // The odometry the scans between updates are placed with: the scans' own (the filter's input) or,
  // when the log's ODOM messages interpolated at the scan stamps (plus a latency) predict the
  // filter's corrected updates clearly better, those (mrslam::chooseOdometry).
  mrslam::OdometryChoice choice;
  std::string odom_clock = "none";
  if (opt.calibrate_odometry && placement_odometry == "auto" && odom_messages.size() >= 2 && slam.initialized()) {
    bool logger_clock = true;
    for (const auto& e : scans) logger_clock = logger_clock && std::isfinite(e.logger_stamp);
    for (const auto& o : odom_messages) logger_clock = logger_clock && std::isfinite(o.logger_stamp);
    std::vector<mrslam::OdomSample> samples;
    samples.reserve(odom_messages.size());
    for (const auto& o : odom_messages) samples.push_back({logger_clock ? o.logger_stamp : o.ipc_stamp, o.pose});
    mrslam::sortByStamp(&samples);
    std::vector<double> stamps;
    stamps.reserve(scans.size());
    for (const auto& e : scans) stamps.push_back(logger_clock ? e.logger_stamp : e.stamp);
    std::vector<uint64_t> updates;
    for (const auto& kv : corrected) updates.push_back(kv.first);
    std::sort(updates.begin(), updates.end());
    odom_clock = logger_clock ? "logger" : "ipc";
    // Every candidate, the scans' own odometry included, is scored by the same replay of the
    // calibration along the final best trajectory. If the scans' own wins, they are placed with the
    // filter's own snapshots (learnt online, along the best particle of each moment), as without
    // ODOM messages.
    choice = mrslam::chooseOdometry(odoms, samples, stamps, updates, corrected, opt.odometry_calibration_prior);
    if (!quiet) {
      std::ostringstream os;
      os.precision(3);
      os << "[slam_offline] placement odometry: ";
      if (choice.use_samples)
        os << "the log's ODOM messages at the scan stamps " << std::showpos << choice.latency << std::noshowpos
           << " s (" << odom_clock << " clock): they predict the filter's updates with "
           << choice.best_error / choice.own_error << " x the error of the scans' own odometry";
      else
        os << "the scans' own (ODOM messages at best " << choice.best_error / choice.own_error << " x its error)";
      std::cerr << os.str() << "\n";
    }
  }
  std::vector<Pose2> poses = mrslam::placeScans(
      choice.use_samples ? choice.odom : odoms, corrected, opt,
      placement_name == "forward" ? mrslam::Placement::kForward : mrslam::Placement::kSmooth, &sig_t, &sig_r,
      !opt.calibrate_odometry ? nullptr : choice.use_samples ? &choice.calibration : &calibrations);
  long localized = 0;
  if (localize && slam.initialized()) {
    // Each scan between updates is matched (GMapping's hill climber) against the best particle's
    // final map, from its smoothed pose. The map was built from that particle's own path, so
    // this removes the odometry drift within an update interval without changing the path.
    const mrslam::GridMap& final_map = slam.particles()[slam.bestParticleIndex()].map;
    const mrslam::ScanMatcher matcher(opt);
    std::atomic<long> moved{0};
    mrslam::ThreadPool pool(std::max(1, opt.threads));
    pool.parallelFor(static_cast<int>(scans.size()), [&](int i) {
      if (corrected.count(scans[i].seq) || !scans[i].odom.isFinite() || sig_t[i] <= 0.0) return;
      const mrslam::PreparedScan ps = matcher.prepare(kept_scans[i], laser_offset);
      if (ps.match.empty()) return;
      Pose2 refined;
      if (matcher.optimize(final_map, poses[i], ps, &refined) > opt.minimumScore && refined.isFinite()) {
        poses[i] = refined;
        moved++;
      }
    });
    localized = moved.load();
  }
  const double total_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  progress.endLine();
  {
    std::ofstream tr(out_dir + "/trajectory.txt");
    char buf[160];
    for (size_t i = 0; i < scans.size(); ++i) {
      std::snprintf(buf, sizeof(buf), "%.6f %.6f %.6f %.6f\n", scans[i].stamp, poses[i].x, poses[i].y, poses[i].theta);
      tr << buf;
    }
  }
  const mrslam::OccupancyGrid full = slam.map();
  const mrslam::OccupancyGrid grid = full_map ? full : cropToKnown(full, kCropMargin);
  if (!writeMap(grid, out_dir)) std::cerr << "slam_offline: cannot write the map to " << out_dir << "\n";

  const double peak_rss_mb = peakRssMb();
  struct rusage ru;
  getrusage(RUSAGE_SELF, &ru);
  long processed = 0;
  for (const auto& kv : status_counts)
    if (kv.first == "updated" || kv.first == "initialized") processed += kv.second;
  std::ofstream js(out_dir + "/stats.json");
  js.precision(10);
  js << "{\n";
  js << "  \"log\": \"" << jsonEscape(log_path) << "\",\n";
  js << "  \"params\": \"" << jsonEscape(params_path) << "\",\n";
  js << "  \"seed\": " << opt.seed << ",\n";
  js << "  \"particles\": " << opt.particles << ",\n";
  js << "  \"threads\": " << opt.threads << ",\n";
  js << "  \"scans_read\": " << scans.size() << ",\n";
  js << "  \"scans_processed\": " << processed << ",\n";
  js << "  \"odom_records\": " << odom_records << ",\n";
  js << "  \"input\": \"" << input_kind << "\",\n";
  js << "  \"malformed_lines\": " << malformed() << ",\n";
  js << "  \"non_monotonic_stamps\": " << non_monotonic << ",\n";
  js << "  \"inferred_range_max\": " << inferred_range_max << ",\n";
  js << "  \"status_counts\": {";
  bool first = true;
  for (const auto& kv : status_counts) {
    js << (first ? "" : ", ") << "\"" << kv.first << "\": " << kv.second;
    first = false;
  }
  js << "},\n";
  js << "  \"resamplings\": " << slam.resamplings() << ",\n";
  js << "  \"wide_search_updates\": " << wide_search_updates << ",\n";
  if (opt.calibrate_odometry) {
    // The learnt systematic odometry error at the end: corrected = d + W d, d = (dx, dy, dtheta).
    const mrslam::OdometryCalibration& cal = slam.odometryCalibration();
    const Eigen::Matrix3d& w = cal.coefficients();
    js << "  \"odometry_calibration\": {\"stretches_used\": " << cal.used() << ", \"travel_scale\": " << 1.0 + w(0, 0)
       << ", \"turn_per_metre_rad\": " << w(2, 0) << ", \"turn_scale\": " << 1.0 + w(2, 2) << ", \"W\": [";
    for (int i = 0; i < 3; ++i)
      js << (i ? ", " : "") << "[" << w(i, 0) << ", " << w(i, 1) << ", " << w(i, 2) << "]";
    js << "]},\n";
  }
  js << "  \"placement\": \"" << placement_name << "\",\n";
  {
    js << "  \"placement_odometry\": {\"source\": \"" << (choice.use_samples ? "odom_messages" : "scans") << "\", \"clock\": \""
       << odom_clock << "\", \"latency_s\": " << choice.latency;
    if (odom_clock != "none" && std::isfinite(choice.own_error) && std::isfinite(choice.best_error))
      js << ", \"prediction_error_scans\": " << choice.own_error << ", \"prediction_error_messages\": " << choice.best_error
         << ", \"best_latency_s\": " << choice.best_latency;
    js << "},\n";
  }
  if (localize) js << "  \"scans_localized\": " << localized << ",\n";
#ifdef MRSLAM_WITH_ROSBAG
  if (bag) js << "  \"scans_without_odometry\": " << scans_without_odometry << ",\n";
#endif
  js << "  \"total_seconds\": " << total_s << ",\n";
  js << "  \"cpu_seconds\": " << (ru.ru_utime.tv_sec + ru.ru_utime.tv_usec * 1e-6 + ru.ru_stime.tv_sec + ru.ru_stime.tv_usec * 1e-6)
     << ",\n";
  js << "  \"ms_per_processed_scan\": {\"median\": " << percentile(ms_processed, 0.5)
     << ", \"p90\": " << percentile(ms_processed, 0.9) << ", \"max\": " << percentile(ms_processed, 1.0) << "},\n";
  js << "  \"peak_rss_mb\": " << peak_rss_mb << ",\n";
  js << "  \"final_neff\": " << slam.lastNeff() << ",\n";
  js << "  \"score_ratio\": {\"median\": " << percentile(score_ratios, 0.5) << ", \"p10\": " << percentile(score_ratios, 0.1)
     << ", \"min\": " << percentile(score_ratios, 0.0) << "},\n";
  js << "  \"neff\": {\"median\": " << percentile(neffs, 0.5) << ", \"p10\": " << percentile(neffs, 0.1)
     << ", \"min\": " << percentile(neffs, 0.0) << "},\n";
  js << "  \"conflict_ratio\": {\"median\": " << percentile(conflict_ratios, 0.5) << ", \"p90\": "
     << percentile(conflict_ratios, 0.9) << ", \"max\": " << percentile(conflict_ratios, 1.0) << "},\n";
  js << "  \"crossing_share\": {\"median\": " << percentile(crossing_shares, 0.5) << ", \"p90\": "
     << percentile(crossing_shares, 0.9) << ", \"max\": " << percentile(crossing_shares, 1.0) << "},\n";
  js << "  \"final_weight_entropy\": " << slam.weightEntropy() << ",\n";
  js << "  \"map\": {\"width\": " << grid.width << ", \"height\": " << grid.height << ", \"resolution\": "
     << grid.resolution << ", \"origin\": [" << grid.origin_x << ", " << grid.origin_y << "], \"cropped\": "
     << (full_map ? "false" : "true") << ", \"full_extent\": [" << full.width << ", " << full.height << "]},\n";
  js << "  \"lost_track\": " << (monitor.lost() ? "true" : "false") << ",\n";
  js << "  \"lost_track_episodes\": " << monitor.episodes() << ",\n";
  auto writeIntervals = [&js](const std::vector<mrslam::LostTrackEpisode>& episodes) {
    js << "[";
    bool first_episode = true;
    for (const auto& e : episodes) {
      js << (first_episode ? "" : ", ") << "{\"start_scan\": " << e.start_scan << ", \"start_stamp\": "
         << std::setprecision(16) << e.start_stamp
         << ", \"end_scan\": " << (e.open ? std::string("null") : std::to_string(e.end_scan)) << ", \"end_stamp\": ";
      if (e.open) js << "null"; else js << e.end_stamp;
      js << std::setprecision(10) << ", \"reason\": \"" << jsonEscape(e.reason) << "\"}";
      first_episode = false;
    }
    js << "],\n";
  };
  js << "  \"lost_track_intervals\": ";
  writeIntervals(monitor.intervals());
  js << "  \"map_conflict_episodes\": " << conflicts.episodes() << ",\n";
  js << "  \"map_conflict_intervals\": ";
  writeIntervals(conflicts.intervals());
  js << "  \"warnings\": [";
  first = true;
  for (const auto& kv : warnings) {
    js << (first ? "" : ", ") << "{\"message\": \"" << jsonEscape(kv.second.first) << "\", \"count\": " << kv.second.second
       << "}";
    first = false;
  }
  js << "]";
  if (!unknown.empty()) {
    js << ",\n  \"ignored_params\": [";
    first = true;
    for (const auto& kv : unknown) {
      js << (first ? "" : ", ") << "\"" << jsonEscape(kv.first) << "\"";
      first = false;
    }
    js << "]";
  }
  js << "\n}\n";
  if (!quiet)
    std::fprintf(stderr, "[slam_offline] %zu scans, %ld processed, %.2f s, median %.1f ms/update, peak RSS %.0f MB%s\n",
                 scans.size(), processed, total_s, percentile(ms_processed, 0.5), peak_rss_mb,
                 monitor.lost() ? ", LOST TRACK (see stats.json)" : "");
  return 0;
}
