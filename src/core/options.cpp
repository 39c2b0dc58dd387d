#include "mrslam/core/options.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace mrslam {

namespace {

bool parseDouble(const std::string& s, double* out) {
  if (s.empty()) return false;
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(s.c_str(), &end);
  if (errno != 0 || end == s.c_str() || *end != '\0') return false;
  *out = v;
  return true;
}

bool parseInt(const std::string& s, long long* out) {
  double v;
  if (!parseDouble(s, &v) || std::floor(v) != v || std::fabs(v) > 9e15) return false;
  *out = static_cast<long long>(v);
  return true;
}

std::string trim(const std::string& s) {
  const size_t a = s.find_first_not_of(" \t\r\n");
  if (a == std::string::npos) return "";
  const size_t b = s.find_last_not_of(" \t\r\n");
  return s.substr(a, b - a + 1);
}

}  // namespace

bool parseBool(const std::string& value, bool* out) {
  if (value == "true" || value == "True" || value == "1")
    *out = true;
  else if (value == "false" || value == "False" || value == "0")
    *out = false;
  else
    return false;
  return true;
}

std::vector<std::string> SlamOptions::validate() const {
  std::vector<std::string> e;
  auto positive = [&](const char* name, double v) {
    if (!(v > 0.0) || !std::isfinite(v)) e.push_back(std::string(name) + " must be > 0");
  };
  auto nonneg = [&](const char* name, double v) {
    if (!(v >= 0.0) || !std::isfinite(v)) e.push_back(std::string(name) + " must be >= 0");
  };
  if (particles < 1) e.push_back("particles must be >= 1");
  positive("delta", delta);
  if (!(xmax > xmin)) e.push_back("xmax must be > xmin");
  if (!(ymax > ymin)) e.push_back("ymax must be > ymin");
  positive("maxUrange", maxUrange);
  if (std::isnan(maxRange)) e.push_back("maxRange must be a number (<= 0 means unset)");
  if (maxRange > 0.0 && maxUrange > maxRange) e.push_back("maxUrange must be <= maxRange");
  positive("sigma", sigma);
  if (kernelSize < 0) e.push_back("kernelSize must be >= 0");
  positive("lstep", lstep);
  positive("astep", astep);
  if (iterations < 0) e.push_back("iterations must be >= 0");
  positive("lsigma", lsigma);
  positive("ogain", ogain);
  if (lskip < 0) e.push_back("lskip must be >= 0");
  if (std::isnan(minimumScore)) e.push_back("minimumScore must be a number");
  nonneg("srr", srr);
  nonneg("srt", srt);
  nonneg("str", str);
  nonneg("stt", stt);
  nonneg("linearUpdate", linearUpdate);
  nonneg("angularUpdate", angularUpdate);
  if (std::isnan(temporalUpdate)) e.push_back("temporalUpdate must be a number (< 0 means off)");
  if (!(resampleThreshold >= 0.0 && resampleThreshold <= 1.0)) e.push_back("resampleThreshold must be in [0, 1]");
  nonneg("llsamplerange", llsamplerange);
  nonneg("llsamplestep", llsamplestep);
  nonneg("lasamplerange", lasamplerange);
  nonneg("lasamplestep", lasamplestep);
  if (llsamplestep > 0.0 && llsamplerange / llsamplestep > 50) e.push_back("llsamplerange / llsamplestep must be <= 50");
  if (lasamplestep > 0.0 && lasamplerange / lasamplestep > 50) e.push_back("lasamplerange / lasamplestep must be <= 50");
  if (!(occ_thresh > 0.0 && occ_thresh < 1.0)) e.push_back("occ_thresh must be in (0, 1)");
  if (!(wide_search_ratio >= 0.0 && wide_search_ratio <= 1.0)) e.push_back("wide_search_ratio must be in [0, 1]");
  nonneg("wide_search_range", wide_search_range);
  if (!(wide_search_angle >= 0.0 && wide_search_angle <= M_PI)) e.push_back("wide_search_angle must be in [0, pi]");
  if (!(odometry_calibration_prior > 0.0)) e.push_back("odometry_calibration_prior must be > 0");
  if (threads < 1 || threads > kMaxThreads) e.push_back("threads must be in [1, " + std::to_string(kMaxThreads) + "]");
  return e;
}

bool SlamOptions::set(const std::string& key, const std::string& value_in) {
  const std::string value = trim(value_in);
  struct D {
    const char* name;
    double SlamOptions::*member;
  };
  struct I {
    const char* name;
    int SlamOptions::*member;
  };
  struct B {
    const char* name;
    bool SlamOptions::*member;
  };
  static const D doubles[] = {
      {"delta", &SlamOptions::delta},
      {"xmin", &SlamOptions::xmin},
      {"ymin", &SlamOptions::ymin},
      {"xmax", &SlamOptions::xmax},
      {"ymax", &SlamOptions::ymax},
      {"maxUrange", &SlamOptions::maxUrange},
      {"maxRange", &SlamOptions::maxRange},
      {"sigma", &SlamOptions::sigma},
      {"lstep", &SlamOptions::lstep},
      {"astep", &SlamOptions::astep},
      {"lsigma", &SlamOptions::lsigma},
      {"ogain", &SlamOptions::ogain},
      {"minimumScore", &SlamOptions::minimumScore},
      {"srr", &SlamOptions::srr},
      {"srt", &SlamOptions::srt},
      {"str", &SlamOptions::str},
      {"stt", &SlamOptions::stt},
      {"linearUpdate", &SlamOptions::linearUpdate},
      {"angularUpdate", &SlamOptions::angularUpdate},
      {"temporalUpdate", &SlamOptions::temporalUpdate},
      {"resampleThreshold", &SlamOptions::resampleThreshold},
      {"llsamplerange", &SlamOptions::llsamplerange},
      {"llsamplestep", &SlamOptions::llsamplestep},
      {"lasamplerange", &SlamOptions::lasamplerange},
      {"lasamplestep", &SlamOptions::lasamplestep},
      {"occ_thresh", &SlamOptions::occ_thresh},
      {"wide_search_ratio", &SlamOptions::wide_search_ratio},
      {"wide_search_range", &SlamOptions::wide_search_range},
      {"wide_search_angle", &SlamOptions::wide_search_angle},
      {"odometry_calibration_prior", &SlamOptions::odometry_calibration_prior},
  };
  static const I ints[] = {
      {"particles", &SlamOptions::particles},
      {"kernelSize", &SlamOptions::kernelSize},
      {"iterations", &SlamOptions::iterations},
      {"lskip", &SlamOptions::lskip},
      {"threads", &SlamOptions::threads},
  };
  for (const auto& d : doubles)
    if (key == d.name) return parseDouble(value, &(this->*d.member));
  for (const auto& i : ints)
    if (key == i.name) {
      long long v;
      if (!parseInt(value, &v) || v < -2147483647LL || v > 2147483647LL) return false;
      this->*i.member = static_cast<int>(v);
      return true;
    }
  static const B bools[] = {
      {"sample_proposal", &SlamOptions::sample_proposal},
      {"free_cell_check", &SlamOptions::free_cell_check},
      {"proposal_prior", &SlamOptions::proposal_prior},
      {"match_refinement", &SlamOptions::match_refinement},
      {"proposal_at_match", &SlamOptions::proposal_at_match},
      {"wide_search", &SlamOptions::wide_search},
      {"calibrate_odometry", &SlamOptions::calibrate_odometry},
      {"calibrate_motion", &SlamOptions::calibrate_motion},
  };
  for (const auto& b : bools)
    if (key == b.name) return parseBool(value, &(this->*b.member));
  if (key == "seed") {
    long long v;
    if (!parseInt(value, &v) || v < 0) return false;
    seed = static_cast<uint64_t>(v);
    return true;
  }
  return false;
}

void loadOptionsFile(const std::string& path, SlamOptions* options, std::map<std::string, std::string>* unknown) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open parameter file " + path);
  SlamOptions probe;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    const size_t hash = line.find('#');
    if (hash != std::string::npos) line = line.substr(0, hash);
    line = trim(line);
    if (line.empty() || line == "---") continue;
    const size_t colon = line.find(':');
    if (colon == std::string::npos)
      throw std::runtime_error(path + ":" + std::to_string(lineno) + ": expected 'key: value'");
    const std::string key = trim(line.substr(0, colon));
    std::string value = trim(line.substr(colon + 1));
    if (value.size() >= 2 && (value.front() == '"' || value.front() == '\'') && value.back() == value.front())
      value = value.substr(1, value.size() - 2);
    if (options->set(key, value)) continue;
    if (probe.set(key, "0")) {  // a known key whose value did not parse
      throw std::runtime_error(path + ":" + std::to_string(lineno) + ": bad value for " + key + ": '" + value + "'");
    }
    if (unknown) (*unknown)[key] = value;
  }
}

}  // namespace mrslam
