#include "mrslam/core/scan_matcher.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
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

// GMapping's endpoint search: the mean hit point nearest to the end point (hx, hy) among the
// obstacle cells of the (2k+1)^2 window around its cell. Returns the squared distance (inf if
// no obstacle) and, if kResidual, the residual end point - mean hit point in (*rx, *ry).
template <bool kResidual, class Reader>
inline double nearestHit(const GridMap& map, Reader& hits, Reader& frees, int k, bool free_check, double hx,
                         double hy, double fx, double fy, double* rx, double* ry) {
  const double mean_k = map.delta() / MapCell::kMeanScale;
  const int ihx = map.worldToCell(hx), ihy = map.worldToCell(hy);
  const int dfx = map.worldToCell(fx) - ihx, dfy = map.worldToCell(fy) - ihy;
  double best = std::numeric_limits<double>::infinity();
  for (int xx = -k; xx <= k; ++xx)
    for (int yy = -k; yy <= k; ++yy) {
      const int px = ihx + xx, py = ihy + yy;
      const MapCell* cell = hits.cell(px, py);
      if (!cell || cell->n == 0 || !(cell->n > ScanMatcher::kFullnessThreshold * cell->visits)) continue;
      const MapCell* fcell = frees.cell(px + dfx, py + dfy);
      if (free_check && fcell && fcell->n && fcell->n >= ScanMatcher::kFullnessThreshold * fcell->visits) continue;
      const double mx = hx - (map.cellCenter(px) + cell->mx * mean_k);
      const double my = hy - (map.cellCenter(py) + cell->my * mean_k);
      const double d2 = mx * mx + my * my;
      if (d2 < best) {
        best = d2;
        if (kResidual) {
          *rx = mx;
          *ry = my;
        }
      }
    }
  return best;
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
  const bool free_check = opt_.free_cell_check;
  for (int idx : scan.match) {
    const PreparedBeam& b = scan.beams[idx];
    const double hx = lp.x + c * b.ex - s * b.ey, hy = lp.y + s * b.ex + c * b.ey;
    const double fx = lp.x + c * b.fx - s * b.fy, fy = lp.y + s * b.fx + c * b.fy;
    const double best = nearestHit<false>(map, hits, frees, k, free_check, hx, hy, fx, fy, nullptr, nullptr);
    const bool found = std::isfinite(best);
    if (found && score_out) sc += expNeg(best * inv_sigma);
    if (kWithLikelihood) l += found ? -best * inv_lsigma : no_hit;
  }
  if (score_out) *score_out = sc;  // callers that need only the likelihood pass nullptr
  if (kWithLikelihood && loglik) *loglik = l;
}

bool ScanMatcher::gaussNewtonStep(const GridMap& map, const Pose2& pose, const PreparedScan& scan, Pose2* out) const {
  const Pose2 lp = pose.oplus(scan.laser);
  const double c = std::cos(lp.theta), s = std::sin(lp.theta);
  const int k = opt_.kernelSize;
  const double inv_sigma = 1.0 / opt_.sigma;
  GridMap::CachedReader hits(map), frees(map);
  const bool free_check = opt_.free_cell_check;
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  Eigen::Vector3d g = Eigen::Vector3d::Zero();
  int used = 0;
  for (int idx : scan.match) {
    const PreparedBeam& b = scan.beams[idx];
    const double hx = lp.x + c * b.ex - s * b.ey, hy = lp.y + s * b.ex + c * b.ey;
    const double fx = lp.x + c * b.fx - s * b.fy, fy = lp.y + s * b.fx + c * b.fy;
    double rx, ry;
    const double d2 = nearestHit<true>(map, hits, frees, k, free_check, hx, hy, fx, fy, &rx, &ry);
    if (!std::isfinite(d2)) continue;  // no obstacle in the window: the score is flat for this beam
    // The beam's score term exp(-d^2/sigma) has the gradient of the weighted squared residual
    // with weight exp(-d^2/sigma): a Gauss-Newton step on the score itself, the association
    // (nearest mean hit) held fixed. Residual r = end point - mean hit; its Jacobian in the
    // robot pose (x, y, theta) is [I | (-(hy - y), hx - x)].
    const double w = expNeg(d2 * inv_sigma);
    const Eigen::Vector3d jx(1.0, 0.0, -(hy - pose.y)), jy(0.0, 1.0, hx - pose.x);
    H.noalias() += w * (jx * jx.transpose() + jy * jy.transpose());
    g.noalias() += w * (jx * rx + jy * ry);
    used++;
  }
  if (used < 3) return false;
  // Solve H delta = -g in the directions the beams constrain; a direction they do not (along a
  // featureless corridor) keeps the hill climber's value.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(H);
  const Eigen::Vector3d ev = es.eigenvalues();
  if (!(ev(2) > 0.0)) return false;
  Eigen::Vector3d delta = Eigen::Vector3d::Zero();
  for (int i = 0; i < 3; ++i)
    if (ev(i) > 1e-6 * ev(2)) delta -= es.eigenvectors().col(i) * (es.eigenvectors().col(i).dot(g) / ev(i));
  *out = Pose2(pose.x + delta(0), pose.y + delta(1), normalizeAngle(pose.theta + delta(2)));
  return out->isFinite();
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
  if (opt_.match_refinement) {
    // Gauss-Newton on the same score from the hill climber's optimum (whose resolution is its
    // last step, lstep / 2^iterations): kept while the score improves; stops once a step is
    // below a tenth of the climber's last step.
    for (int it = 0; it < kRefinementIterations; ++it) {
      Pose2 cand;
      if (!gaussNewtonStep(map, current, scan, &cand)) break;
      const double cand_score = cachedScore(cand);
      if (!(cand_score > best_score)) break;
      const bool small = std::fabs(cand.x - current.x) < 0.1 * ldelta && std::fabs(cand.y - current.y) < 0.1 * ldelta &&
                         std::fabs(normalizeAngle(cand.theta - current.theta)) < 0.1 * adelta;
      current = cand;
      best_score = cand_score;
      if (small) break;
    }
  }
  *best = current;
  return best_score;
}

double ScanMatcher::wideSearch(const GridMap& map, const Pose2& init, const PreparedScan& scan, double linear_range,
                               double angle_range, Pose2* best, double* runner_up, ThreadPool* pool) const {
  const double lstep = 2.0 * map.delta();
  const int nl = static_cast<int>(std::floor(linear_range / lstep + 1e-9));
  const int na = static_cast<int>(std::floor(angle_range / kWideAngleStep + 1e-9));
  const int nside = 2 * nl + 1;
  const int k = std::max(1, opt_.kernelSize);
  const double inv_sigma = 1.0 / opt_.sigma;
  const bool free_check = opt_.free_cell_check;
  // The grid only ranks the starts of the hill climbs, which score every beam: at most
  // kWideGridBeams evenly spread beams are enough for it.
  std::vector<int> beams;
  const size_t m = scan.match.size(), nb = std::min<size_t>(m, kWideGridBeams);
  for (size_t j = 0; j < nb; ++j) beams.push_back(scan.match[j * m / nb]);
  std::vector<double> grid(static_cast<size_t>(2 * na + 1) * nside * nside);
  // One heading's slice of the grid; slices are independent (parallel on the caller's pool).
  auto slice = [&](int h) {
    const int ia = h - na;
    GridMap::CachedReader hits(map), frees(map);
    std::vector<double> hx(beams.size()), hy(hx.size()), fx(hx.size()), fy(hx.size());
    const Pose2 pose(init.x, init.y, normalizeAngle(init.theta + ia * kWideAngleStep));
    const Pose2 lp = pose.oplus(scan.laser);
    const double c = std::cos(lp.theta), s = std::sin(lp.theta);
    for (size_t j = 0; j < beams.size(); ++j) {  // end points at the centre position, this heading
      const PreparedBeam& b = scan.beams[beams[j]];
      hx[j] = lp.x + c * b.ex - s * b.ey;
      hy[j] = lp.y + s * b.ex + c * b.ey;
      if (free_check) {
        fx[j] = lp.x + c * b.fx - s * b.fy;
        fy[j] = lp.y + s * b.fx + c * b.fy;
      }
    }
    for (int ix = -nl; ix <= nl; ++ix)
      for (int iy = -nl; iy <= nl; ++iy) {
        const double dx = ix * lstep, dy = iy * lstep;
        double sc = 0.0;
        for (size_t j = 0; j < hx.size(); ++j) {
          const double d2 = nearestHit<false>(map, hits, frees, k, free_check, hx[j] + dx, hy[j] + dy, fx[j] + dx,
                                              fy[j] + dy, nullptr, nullptr);
          if (std::isfinite(d2)) sc += expNeg(d2 * inv_sigma);
        }
        grid[(static_cast<size_t>(ia + na) * nside + (ix + nl)) * nside + (iy + nl)] = sc;
      }
  };
  if (pool) {
    pool->parallelFor(2 * na + 1, slice);
  } else {
    for (int h = 0; h <= 2 * na; ++h) slice(h);
  }
  // The kWideStarts best grid poses that are distinct places (greedy non-maximum suppression:
  // none within kWideDistinctM and kWideDistinctRad of a better one).
  // All of them are ranked: the poses of one place number ~(2 kWideDistinctM / step)^2 (2
  // kWideDistinctRad / kWideAngleStep), more than any fixed bound at fine resolutions.
  std::vector<int> order(grid.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return grid[a] > grid[b] || (grid[a] == grid[b] && a < b); });
  auto gridPose = [&](int i) {
    const int iy = i % nside - nl, ix = (i / nside) % nside - nl, ia = i / (nside * nside) - na;
    return Pose2(init.x + ix * lstep, init.y + iy * lstep, normalizeAngle(init.theta + ia * kWideAngleStep));
  };
  // (with a margin: the thresholds are whole numbers of grid steps, which rounding must not decide)
  auto distinct = [](const Pose2& a, const Pose2& b) {
    return std::hypot(a.x - b.x, a.y - b.y) > kWideDistinctM + 1e-6 ||
           std::fabs(normalizeAngle(a.theta - b.theta)) > kWideDistinctRad + 1e-6;
  };
  std::vector<Pose2> starts;
  for (size_t o = 0; o < order.size() && static_cast<int>(starts.size()) < kWideStarts; ++o) {
    const Pose2 q = gridPose(order[o]);
    bool fresh = true;
    for (const Pose2& t : starts) fresh = fresh && distinct(q, t);
    if (fresh) starts.push_back(q);
  }
  // Hill climbs from the odometry guess and from each start.
  std::vector<std::pair<double, Pose2>> found(starts.size() + 1);
  auto climb = [&](int i) {
    found[i].first = optimize(map, i == 0 ? init : starts[i - 1], scan, &found[i].second);
  };
  if (pool) {
    pool->parallelFor(static_cast<int>(found.size()), climb);
  } else {
    for (int i = 0; i < static_cast<int>(found.size()); ++i) climb(i);
  }
  size_t b = 0;
  for (size_t i = 1; i < found.size(); ++i)
    if (found[i].first > found[b].first) b = i;
  *best = found[b].second;
  if (runner_up) {
    double second = 0.0;
    for (const auto& f : found)
      if (distinct(f.second, *best)) second = std::max(second, f.first);
    *runner_up = found[b].first > 0.0 ? second / found[b].first : 0.0;
  }
  return found[b].first;
}

void ScanMatcher::registerScan(GridMap* map, const Pose2& pose, const PreparedScan& scan) const {
  const Pose2 lp = pose.oplus(scan.laser);
  const double c = std::cos(lp.theta), s = std::sin(lp.theta);
  for (const PreparedBeam& b : scan.beams) {
    const double ex = lp.x + c * b.ex - s * b.ey, ey = lp.y + s * b.ex + c * b.ey;
    map->traceBeam(lp.x, lp.y, ex, ey, b.hit);
  }
}

void ScanMatcher::consistency(const GridMap& map, const Pose2& pose, const PreparedScan& scan, int* supported,
                              int* conflicting, int* crossing) const {
  int sup = 0, con = 0, cross = 0;
  const Pose2 lp = pose.oplus(scan.laser);
  const double c = std::cos(lp.theta), s = std::sin(lp.theta);
  GridMap::CachedReader reader(map);
  for (const PreparedBeam& b : scan.beams) {
    if (crossing) {
      // Walk the beam in half-cell steps up to 3 cells before its end; a confident obstacle on
      // the way (seen hit at least kConflictMinVisits times, hit ratio > 0.5) is one the laser
      // now sees through.
      const double len = std::hypot(b.ex, b.ey);
      const double stop = len - 3.0 * map.delta();
      if (stop > 0.0) {
        const double ux = (c * b.ex - s * b.ey) / len, uy = (s * b.ex + c * b.ey) / len;
        int lx = 1 << 30, ly = 1 << 30;
        for (double t = 0.0; t < stop; t += 0.5 * map.delta()) {
          const int cx = map.worldToCell(lp.x + ux * t), cy = map.worldToCell(lp.y + uy * t);
          if (cx == lx && cy == ly) continue;
          lx = cx;
          ly = cy;
          const MapCell* cell = reader.cell(cx, cy);
          if (cell && cell->n >= kConflictMinVisits && 2 * cell->n > cell->visits) {
            ++cross;
            break;
          }
        }
      }
    }
    if (!b.hit) continue;
    const int ix = map.worldToCell(lp.x + c * b.ex - s * b.ey), iy = map.worldToCell(lp.y + s * b.ex + c * b.ey);
    bool obstacle = false, all_free = true;
    for (int dy = -1; dy <= 1 && !obstacle; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const MapCell* cell = reader.cell(ix + dx, iy + dy);
        if (!cell || cell->visits == 0) {
          all_free = false;
          continue;
        }
        if (cell->n > kFullnessThreshold * cell->visits) {
          obstacle = true;
          break;
        }
      }
    if (obstacle) {
      ++sup;
    } else if (all_free) {
      const MapCell* end = reader.cell(ix, iy);
      if (end && end->visits >= kConflictMinVisits) ++con;
    }
  }
  *supported = sup;
  *conflicting = con;
  if (crossing) *crossing = cross;
}

}  // namespace mrslam
