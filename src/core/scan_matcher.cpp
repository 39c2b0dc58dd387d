#include "mrslam/core/scan_matcher.h"

#include <cmath>
#include <limits>
#include <utility>
#include <vector>

namespace mrslam {

namespace {
// exp(-x) for x >= 0: degree-9 Taylor series below 0.5 (error < 1e-9; the matcher's endpoint
// distances land there), libm beyond.
inline double expNeg(double x) {
  if (x >= 0.5) return std::exp(-x);
  const double y = -x;
  return 1.0 + y * (1.0 + y * (1.0 / 2 + y * (1.0 / 6 + y * (1.0 / 24 + y * (1.0 / 120 + y * (1.0 / 720 +
         y * (1.0 / 5040 + y * (1.0 / 40320 + y * (1.0 / 362880)))))))));
}
}  // namespace

ScanMatcher::ScanMatcher(const SlamOptions& options) : opt_(options) {}

PreparedScan ScanMatcher::prepare(const LaserScan& scan, const Pose2& laser_in_base) const {
  PreparedScan out;
  out.laser = laser_in_base;
  out.stats.total = static_cast<int>(scan.ranges.size());
  out.beams.reserve(scan.ranges.size());
  double max_range = opt_.maxRange;
  if (!(max_range > 0.0)) {
    // slam_gmapping: maxRange defaults to the sensor's range_max - 0.01.
    max_range = (scan.range_max > 0.0 && std::isfinite(scan.range_max)) ? scan.range_max - 0.01
                                                                          : std::numeric_limits<double>::infinity();
  }
  const double usable = opt_.maxUrange;
  const double free_step = opt_.delta * std::sqrt(2.0);
  int skip = 0;
  for (size_t i = 0; i < scan.ranges.size(); ++i) {
    const double r = scan.ranges[i];
    if (std::isnan(r)) {
      out.stats.nan++;
      continue;
    }
    if (r <= 0.0 || r < scan.range_min) {  // -inf, 0, below range_min: invalid per REP 117
      out.stats.too_close++;
      continue;
    }
    bool hit = true;
    double d = r;
    if (std::isinf(r)) {  // +inf: no return within the sensor's range: free up to it (and maxUrange)
      hit = false;
      d = std::min(usable, max_range);
      if (!std::isfinite(d)) {  // neither the sensor nor maxUrange bounds the ray: unusable
        out.stats.too_far++;
        continue;
      }
    } else if (r > max_range) {
      out.stats.too_far++;
      continue;
    } else if (r >= usable) {
      hit = false;
      d = usable;
    }
    const double a = scan.angle_min + static_cast<double>(i) * scan.angle_increment;
    const double c = std::cos(a), s = std::sin(a);
    PreparedBeam b;
    b.ex = d * c;
    b.ey = d * s;
    const double df = std::max(0.0, d - free_step);
    b.fx = df * c;
    b.fy = df * s;
    b.hit = hit;
    if (hit) {
      out.stats.hits++;
      // GMapping's lskip: use one beam, then skip lskip beams.
      if (skip == 0) out.match.push_back(static_cast<int>(out.beams.size()));
      skip = (skip + 1) % (opt_.lskip + 1);
    } else {
      out.stats.free_only++;
    }
    out.beams.push_back(b);
  }
  return out;
}

template <bool kWithLikelihood>
void ScanMatcher::evaluate(const GridMap& map, const Pose2& pose, const PreparedScan& scan, double* loglik,
                           double* score_out) const {
  const Pose2 lp = pose.oplus(scan.laser);
  const double c = std::cos(lp.theta), s = std::sin(lp.theta);
  const int k = opt_.kernelSize;
  const double inv_sigma = 1.0 / opt_.sigma;
  const double inv_lsigma = 1.0 / opt_.lsigma;
  const double no_hit = kNullLikelihood * inv_lsigma;
  double sc = 0.0, l = 0.0;
  GridMap::CachedReader hits(map), frees(map);
  const double mean_k = map.delta() / MapCell::kMeanScale;
  const bool free_check = opt_.free_cell_check;
  for (int idx : scan.match) {
    const PreparedBeam& b = scan.beams[idx];
    const double hx = lp.x + c * b.ex - s * b.ey, hy = lp.y + s * b.ex + c * b.ey;
    const double fx = lp.x + c * b.fx - s * b.fy, fy = lp.y + s * b.fx + c * b.fy;
    const int ihx = map.worldToCell(hx), ihy = map.worldToCell(hy);
    const int dfx = map.worldToCell(fx) - ihx, dfy = map.worldToCell(fy) - ihy;
    double best = std::numeric_limits<double>::infinity();
    for (int xx = -k; xx <= k; ++xx)
      for (int yy = -k; yy <= k; ++yy) {
        const int px = ihx + xx, py = ihy + yy;
        const MapCell* cell = hits.cell(px, py);
        if (!cell || cell->n == 0 || !(cell->n > kFullnessThreshold * cell->visits)) continue;
        const MapCell* fcell = frees.cell(px + dfx, py + dfy);
        if (free_check && fcell && fcell->n && fcell->n >= kFullnessThreshold * fcell->visits) continue;
        const double mx = hx - (map.cellCenter(px) + cell->mx * mean_k);
        const double my = hy - (map.cellCenter(py) + cell->my * mean_k);
        const double d2 = mx * mx + my * my;
        if (d2 < best) best = d2;
      }
    const bool found = std::isfinite(best);
    if (found && score_out) sc += expNeg(best * inv_sigma);
    if (kWithLikelihood) l += found ? -best * inv_lsigma : no_hit;
  }
  if (score_out) *score_out = sc;  // callers that need only the likelihood pass nullptr
  if (kWithLikelihood && loglik) *loglik = l;
}

double ScanMatcher::score(const GridMap& map, const Pose2& pose, const PreparedScan& scan) const {
  double s = 0.0;
  evaluate<false>(map, pose, scan, nullptr, &s);
  return s;
}

void ScanMatcher::likelihoodAndScore(const GridMap& map, const Pose2& pose, const PreparedScan& scan,
                                     double* loglik, double* score) const {
  evaluate<true>(map, pose, scan, loglik, score);
}

double ScanMatcher::optimize(const GridMap& map, const Pose2& init, const PreparedScan& scan, Pose2* best) const {
  double best_score = -1.0;
  Pose2 current = init;
  double current_score = score(map, current, scan);
  double adelta = opt_.astep, ldelta = opt_.lstep;
  int refinement = 0;
  // The climb revisits poses (a move back, or a halved step landing on an old pose): the score
  // is a pure function of the pose, so evaluated poses are remembered.
  std::vector<std::pair<Pose2, double>> seen;
  seen.reserve(128);
  seen.emplace_back(current, current_score);
  auto cachedScore = [&](const Pose2& q) {
    for (const auto& e : seen)
      if (std::fabs(e.first.x - q.x) < 1e-9 && std::fabs(e.first.y - q.y) < 1e-9 &&
          std::fabs(e.first.theta - q.theta) < 1e-9)
        return e.second;
    const double v = score(map, q, scan);
    seen.emplace_back(q, v);
    return v;
  };
  // Same loop as GMapping's ScanMatcher::optimize: a round tries the six moves from the
  // current pose; a round without improvement halves the steps.
  do {
    if (best_score >= current_score) {
      refinement++;
      adelta *= 0.5;
      ldelta *= 0.5;
    }
    best_score = current_score;
    Pose2 best_local = current;
    const Pose2 moves[6] = {{ldelta, 0, 0}, {-ldelta, 0, 0}, {0, -ldelta, 0},
                            {0, ldelta, 0}, {0, 0, adelta},  {0, 0, -adelta}};
    for (const Pose2& m : moves) {
      const Pose2 local(current.x + m.x, current.y + m.y, normalizeAngle(current.theta + m.theta));
      const double local_score = cachedScore(local);
      if (local_score > current_score) {
        current_score = local_score;
        best_local = local;
      }
    }
    current = best_local;
  } while (current_score > best_score || refinement < opt_.iterations);
  *best = current;
  return best_score;
}

void ScanMatcher::registerScan(GridMap* map, const Pose2& pose, const PreparedScan& scan) const {
  const Pose2 lp = pose.oplus(scan.laser);
  const double c = std::cos(lp.theta), s = std::sin(lp.theta);
  for (const PreparedBeam& b : scan.beams) {
    const double ex = lp.x + c * b.ex - s * b.ey, ey = lp.y + s * b.ex + c * b.ey;
    map->traceBeam(lp.x, lp.y, ex, ey, b.hit);
  }
}

}  // namespace mrslam
