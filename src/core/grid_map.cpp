#include "mrslam/core/grid_map.h"

#include <algorithm>
#include <cstdlib>
#include <stdexcept>

namespace mrslam {

GridMap::GridMap(double delta, double xmin, double ymin, double xmax, double ymax)
    : delta_(delta), inv_delta_(1.0 / delta) {
  if (!(delta > 0.0) || !std::isfinite(delta)) throw std::invalid_argument("GridMap: delta must be > 0");
  if (!(xmax > xmin) || !(ymax > ymin)) throw std::invalid_argument("GridMap: empty initial extent");
  init_ix0_ = worldToCell(xmin);
  init_iy0_ = worldToCell(ymin);
  init_ix1_ = std::max(init_ix0_ + 1, static_cast<int>(std::ceil(xmax * inv_delta_)));
  init_iy1_ = std::max(init_iy0_ + 1, static_cast<int>(std::ceil(ymax * inv_delta_)));
  tx0_ = init_ix0_ >> kTileBits;
  ty0_ = init_iy0_ >> kTileBits;
  tw_ = ((init_ix1_ - 1) >> kTileBits) - tx0_ + 1;
  th_ = ((init_iy1_ - 1) >> kTileBits) - ty0_ + 1;
  tiles_.resize(static_cast<size_t>(tw_) * th_);
}

void GridMap::ensureTile(int tx, int ty) {
  if (tx >= tx0_ && tx < tx0_ + tw_ && ty >= ty0_ && ty < ty0_ + th_) return;
  // Grow by at least a quarter of the current size so repeated growth stays amortised.
  const int mx = std::max(4, tw_ / 4), my = std::max(4, th_ / 4);
  int nx0 = tx0_, ny0 = ty0_, nx1 = tx0_ + tw_, ny1 = ty0_ + th_;
  if (tx < nx0) nx0 = tx - mx;
  if (tx >= nx1) nx1 = tx + 1 + mx;
  if (ty < ny0) ny0 = ty - my;
  if (ty >= ny1) ny1 = ty + 1 + my;
  const int nw = nx1 - nx0, nh = ny1 - ny0;
  std::vector<std::shared_ptr<Tile>> grown(static_cast<size_t>(nw) * nh);
  for (int y = 0; y < th_; ++y)
    for (int x = 0; x < tw_; ++x)
      grown[static_cast<size_t>(y + ty0_ - ny0) * nw + (x + tx0_ - nx0)] =
          std::move(tiles_[static_cast<size_t>(y) * tw_ + x]);
  tiles_.swap(grown);
  tx0_ = nx0;
  ty0_ = ny0;
  tw_ = nw;
  th_ = nh;
}

MapCell& GridMap::mutableCell(int ix, int iy) {
  const int tx = ix >> kTileBits, ty = iy >> kTileBits;
  ensureTile(tx, ty);
  std::shared_ptr<Tile>& sp = tiles_[static_cast<size_t>(ty - ty0_) * tw_ + (tx - tx0_)];
  if (!sp) {
    sp = std::make_shared<Tile>();
  } else if (sp.use_count() > 1) {
    sp = std::make_shared<Tile>(*sp);  // copy on write: other maps keep the old tile
  } else {
    // Sole owner: pairs with the release in another map's reference drop after its clone.
    std::atomic_thread_fence(std::memory_order_acquire);
  }
  return sp->cells[((iy & kTileMask) << kTileBits) | (ix & kTileMask)];
}

void GridMap::updateHit(double wx, double wy) {
  const int ix = worldToCell(wx), iy = worldToCell(wy);
  MapCell& c = mutableCell(ix, iy);
  c.addVisit();
  c.n++;
  // Running mean of the hit points, in cell units relative to the centre.
  const double ox = std::max(-0.5, std::min(0.5, (wx - cellCenter(ix)) * inv_delta_));
  const double oy = std::max(-0.5, std::min(0.5, (wy - cellCenter(iy)) * inv_delta_));
  const double inv_s = 1.0 / MapCell::kMeanScale;
  const double mx = c.mx * inv_s, my = c.my * inv_s;
  c.mx = static_cast<int16_t>(std::lround((mx + (ox - mx) / c.n) * MapCell::kMeanScale));
  c.my = static_cast<int16_t>(std::lround((my + (oy - my) / c.n) * MapCell::kMeanScale));
}

void GridMap::traceBeam(double ox, double oy, double ex, double ey, bool hit) {
  int x0 = worldToCell(ox), y0 = worldToCell(oy);
  const int x1 = worldToCell(ex), y1 = worldToCell(ey);
  const int dx = std::abs(x1 - x0), dy = -std::abs(y1 - y0);
  const int sx = x0 < x1 ? 1 : -1, sy = y0 < y1 ? 1 : -1;
  int err = dx + dy;
  while (x0 != x1 || y0 != y1) {
    updateFree(x0, y0);
    const int e2 = 2 * err;
    if (e2 >= dy) {
      err += dy;
      x0 += sx;
    }
    if (e2 <= dx) {
      err += dx;
      y0 += sy;
    }
  }
  if (hit) updateHit(ex, ey);
}

size_t GridMap::tileCount() const {
  size_t n = 0;
  for (const auto& t : tiles_) n += t ? 1 : 0;
  return n;
}

size_t GridMap::uniqueTileCount() const {
  size_t n = 0;
  for (const auto& t : tiles_) n += (t && t.use_count() == 1) ? 1 : 0;
  return n;
}

void GridMap::extentCells(int* ix0, int* iy0, int* ix1, int* iy1) const {
  int bx0 = init_ix0_, by0 = init_iy0_, bx1 = init_ix1_, by1 = init_iy1_;
  for (int y = 0; y < th_; ++y)
    for (int x = 0; x < tw_; ++x)
      if (tiles_[static_cast<size_t>(y) * tw_ + x]) {
        bx0 = std::min(bx0, (x + tx0_) << kTileBits);
        by0 = std::min(by0, (y + ty0_) << kTileBits);
        bx1 = std::max(bx1, (x + tx0_ + 1) << kTileBits);
        by1 = std::max(by1, (y + ty0_ + 1) << kTileBits);
      }
  *ix0 = bx0;
  *iy0 = by0;
  *ix1 = bx1;
  *iy1 = by1;
}

OccupancyGrid cropToKnown(const OccupancyGrid& g, int margin) {
  int c0 = g.width, c1 = -1, r0 = g.height, r1 = -1;
  for (int r = 0; r < g.height; ++r) {
    const int8_t* row = &g.data[static_cast<size_t>(r) * g.width];
    for (int c = 0; c < g.width; ++c)
      if (row[c] >= 0) {
        c0 = std::min(c0, c);
        c1 = std::max(c1, c);
        r0 = std::min(r0, r);
        r1 = std::max(r1, r);
      }
  }
  if (c1 < 0) return g;
  c0 = std::max(0, c0 - margin);
  r0 = std::max(0, r0 - margin);
  c1 = std::min(g.width - 1, c1 + margin);
  r1 = std::min(g.height - 1, r1 + margin);
  OccupancyGrid out;
  out.width = c1 - c0 + 1;
  out.height = r1 - r0 + 1;
  out.resolution = g.resolution;
  out.origin_x = g.origin_x + c0 * g.resolution;
  out.origin_y = g.origin_y + r0 * g.resolution;
  out.data.resize(static_cast<size_t>(out.width) * out.height);
  for (int r = 0; r < out.height; ++r)
    std::copy_n(&g.data[static_cast<size_t>(r + r0) * g.width + c0], out.width,
                &out.data[static_cast<size_t>(r) * out.width]);
  return out;
}


OccupancyGrid GridMap::toOccupancyGrid(double occ_thresh) const {
  int ix0, iy0, ix1, iy1;
  extentCells(&ix0, &iy0, &ix1, &iy1);
  OccupancyGrid g;
  g.width = ix1 - ix0;
  g.height = iy1 - iy0;
  g.resolution = delta_;
  g.origin_x = ix0 * delta_;
  g.origin_y = iy0 * delta_;
  g.data.assign(static_cast<size_t>(g.width) * g.height, -1);
  for (int iy = iy0; iy < iy1; ++iy)
    for (int ix = ix0; ix < ix1; ++ix) {
      const double occ = occupancy(ix, iy);
      if (occ < 0.0) continue;
      g.data[static_cast<size_t>(iy - iy0) * g.width + (ix - ix0)] = occ > occ_thresh ? 100 : 0;
    }
  return g;
}

}  // namespace mrslam
