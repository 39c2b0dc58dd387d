#include "mrslam/core/carmen_log.h"

#include <bzlib.h>
#include <zlib.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <vector>

namespace mrslam {

namespace {

class PlainReader : public LineReader {
 public:
  explicit PlainReader(const std::string& path) : in_(path) {
    if (!in_) throw std::runtime_error("cannot open " + path);
  }
  bool getLine(std::string* line) override { return static_cast<bool>(std::getline(in_, *line)); }

 private:
  std::ifstream in_;
};

class GzReader : public LineReader {
 public:
  explicit GzReader(const std::string& path) : f_(gzopen(path.c_str(), "rb")), path_(path) {
    if (!f_) throw std::runtime_error("cannot open " + path);
  }
  ~GzReader() override { gzclose(f_); }
  bool getLine(std::string* line) override {
    line->clear();
    char buf[65536];
    for (;;) {
      if (!gzgets(f_, buf, sizeof(buf))) {
        int err = 0;
        gzerror(f_, &err);
        if (err != Z_OK && err != Z_STREAM_END) throw std::runtime_error("gzip error in " + path_);
        return !line->empty();
      }
      line->append(buf);
      if (!line->empty() && line->back() == '\n') {
        line->pop_back();
        return true;
      }
    }
  }

 private:
  gzFile f_;
  std::string path_;
};

class Bz2Reader : public LineReader {
 public:
  explicit Bz2Reader(const std::string& path) : path_(path) {
    fp_ = std::fopen(path.c_str(), "rb");
    if (!fp_) throw std::runtime_error("cannot open " + path);
    int err = 0;
    bz_ = BZ2_bzReadOpen(&err, fp_, 0, 0, nullptr, 0);
    if (err != BZ_OK) {
      std::fclose(fp_);
      throw std::runtime_error("cannot read bzip2 stream of " + path);
    }
  }
  ~Bz2Reader() override {
    int err = 0;
    BZ2_bzReadClose(&err, bz_);
    std::fclose(fp_);
  }
  bool getLine(std::string* line) override {
    line->clear();
    for (;;) {
      if (pos_ >= len_) {
        if (eof_) return !line->empty();
        fill();
        continue;
      }
      const char* start = buf_.data() + pos_;
      const void* nl = std::memchr(start, '\n', len_ - pos_);
      if (nl) {
        const size_t n = static_cast<const char*>(nl) - start;
        line->append(start, n);
        pos_ += n + 1;
        return true;
      }
      line->append(start, len_ - pos_);
      pos_ = len_;
    }
  }

 private:
  void fill() {
    int err = 0;
    buf_.resize(1 << 16);
    const int n = BZ2_bzRead(&err, bz_, buf_.data(), static_cast<int>(buf_.size()));
    if (err != BZ_OK && err != BZ_STREAM_END) throw std::runtime_error("bzip2 error in " + path_);
    len_ = n > 0 ? n : 0;
    pos_ = 0;
    if (err == BZ_STREAM_END) eof_ = true;  // concatenated streams are not supported
  }
  std::string path_;
  FILE* fp_ = nullptr;
  BZFILE* bz_ = nullptr;
  std::vector<char> buf_;
  size_t pos_ = 0, len_ = 0;
  bool eof_ = false;
};

// Splits on whitespace without allocating per token.
void tokenize(const std::string& line, std::vector<const char*>* tok, std::string* storage) {
  *storage = line;
  tok->clear();
  char* p = &(*storage)[0];
  char* end = p + storage->size();
  while (p < end) {
    while (p < end && (*p == ' ' || *p == '\t' || *p == '\r')) *p++ = '\0';
    if (p >= end) break;
    tok->push_back(p);
    while (p < end && *p != ' ' && *p != '\t' && *p != '\r') ++p;
  }
}

bool num(const char* s, double* v) {
  char* end = nullptr;
  *v = std::strtod(s, &end);
  return end != s && *end == '\0';
}

// The logger_timestamp, the field at tok[i] (ODOM, FLASER and ROBOTLASER1 end with ipc_timestamp,
// ipc_hostname, logger_timestamp); NaN when the line has none.
void loggerStamp(const std::vector<const char*>& tok, size_t i, CarmenRecord* rec) {
  double v;
  rec->logger_stamp = (i < tok.size() && num(tok[i], &v) && std::isfinite(v)) ? v : std::numeric_limits<double>::quiet_NaN();
}

}  // namespace

std::unique_ptr<LineReader> LineReader::open(const std::string& path) {
  unsigned char magic[3] = {0, 0, 0};
  {
    FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) throw std::runtime_error("cannot open " + path);
    const size_t n = std::fread(magic, 1, 3, f);
    std::fclose(f);
    if (n < 2) return std::unique_ptr<LineReader>(new PlainReader(path));
  }
  if (magic[0] == 0x1f && magic[1] == 0x8b) return std::unique_ptr<LineReader>(new GzReader(path));
  if (magic[0] == 'B' && magic[1] == 'Z' && magic[2] == 'h') return std::unique_ptr<LineReader>(new Bz2Reader(path));
  return std::unique_ptr<LineReader>(new PlainReader(path));
}

void CarmenReader::flaserGeometry(int beams, double* angle_min, double* angle_increment) {
  *angle_min = -M_PI / 2;
  if (beams == 180 || beams == 181)
    *angle_increment = M_PI / 180;
  else if (beams == 360 || beams == 361)
    *angle_increment = M_PI / 360;
  else if (beams == 540 || beams == 541)
    *angle_increment = M_PI / 540;
  else
    *angle_increment = beams > 1 ? M_PI / (beams - 1) : 0.0;
}

CarmenReader::CarmenReader(const std::string& path) : in_(LineReader::open(path)) {}

bool CarmenReader::parseLine(const std::string& line, CarmenRecord* rec, bool* known_type) {
  thread_local std::vector<const char*> tok;
  thread_local std::string storage;
  tokenize(line, &tok, &storage);
  *known_type = false;
  if (tok.empty()) return false;
  const std::string type = tok[0];
  std::vector<double> v;
  auto readNums = [&](size_t from, size_t to) {  // [from, to)
    v.clear();
    for (size_t i = from; i < to; ++i) {
      double x;
      if (!num(tok[i], &x)) return false;
      v.push_back(x);
    }
    return true;
  };
  if (type == "ODOM") {
    *known_type = true;
    if (tok.size() < 8 || !readNums(1, 8)) return false;
    rec->type = CarmenRecord::Type::kOdom;
    rec->tag = type;
    rec->odom = Pose2(v[0], v[1], v[2]);
    rec->stamp = v[6];
    loggerStamp(tok, 9, rec);
    return true;
  }
  if (type == "FLASER") {
    *known_type = true;
    double nb;
    if (tok.size() < 2 || !num(tok[1], &nb) || nb < 0 || nb > 100000) return false;
    const size_t n = static_cast<size_t>(nb);
    if (tok.size() < 2 + n + 7 || !readNums(2, 2 + n + 7)) return false;
    rec->type = CarmenRecord::Type::kLaser;
    rec->tag = type;
    rec->scan.ranges.assign(v.begin(), v.begin() + n);
    flaserGeometry(static_cast<int>(n), &rec->scan.angle_min, &rec->scan.angle_increment);
    rec->scan.range_min = 0.0;
    rec->scan.range_max = 0.0;  // FLASER does not say
    rec->laser_pose = Pose2(v[n], v[n + 1], v[n + 2]);
    rec->odom = Pose2(v[n + 3], v[n + 4], v[n + 5]);
    rec->stamp = rec->scan.stamp = v[n + 6];
    loggerStamp(tok, 2 + n + 8, rec);
    return true;
  }
  if (type == "ROBOTLASER1") {
    *known_type = true;
    if (tok.size() < 9 || !readNums(1, 9)) return false;
    const double start = v[1], res = v[3], maxr = v[4];
    const double nb = v[7];
    if (nb < 0 || nb > 100000) return false;
    const size_t n = static_cast<size_t>(nb);
    if (tok.size() < 9 + n + 1 || !readNums(9, 9 + n)) return false;
    std::vector<float> ranges(v.begin(), v.end());
    double nr;
    if (!num(tok[9 + n], &nr) || nr < 0 || nr > 100000) return false;
    const size_t base = 9 + n + 1 + static_cast<size_t>(nr);
    if (tok.size() < base + 12 || !readNums(base, base + 12)) return false;
    rec->type = CarmenRecord::Type::kLaser;
    rec->tag = type;
    rec->scan.ranges = std::move(ranges);
    rec->scan.angle_min = start;
    rec->scan.angle_increment = res;
    rec->scan.range_min = 0.0;
    rec->scan.range_max = maxr;
    rec->laser_pose = Pose2(v[0], v[1], v[2]);
    rec->odom = Pose2(v[3], v[4], v[5]);
    rec->stamp = rec->scan.stamp = v[11];
    loggerStamp(tok, base + 13, rec);
    return true;
  }
  return false;
}

bool CarmenReader::next(CarmenRecord* rec) {
  std::string line;
  while (in_->getLine(&line)) {
    ++lines_;
    if (line.empty() || line[0] == '#') continue;
    bool known = false;
    if (parseLine(line, rec, &known)) return true;
    if (known)
      ++malformed_;
    else
      ++skipped_;
  }
  return false;
}

}  // namespace mrslam
