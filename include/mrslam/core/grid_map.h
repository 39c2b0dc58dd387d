/**
 * @file grid_map.h
 * @brief Sparse, growing, copy-on-write grid of GMapping point accumulators.
 *
 * The grid is split in square tiles held by std::shared_ptr. Copying a GridMap copies only the
 * tile directory: the copy shares every tile, and a tile is cloned the first time one of its
 * owners writes to it. Memory therefore grows with the explored area (plus the tiles the
 * particles changed since they were last resampled), not with particles x area.
 *
 * Thread safety: const access is safe from many threads. Different GridMap objects may be
 * written concurrently even when they share tiles (the clone decision uses the atomic reference
 * count); one GridMap must not be written from two threads at once.
 */
#ifndef MRSLAM_CORE_GRID_MAP_H
#define MRSLAM_CORE_GRID_MAP_H

#include <atomic>
#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

namespace mrslam {

/**
 * @brief One cell: GMapping's PointAccumulator (mean hit point, hits, visits) in 8 bytes.
 *
 * Compact so that scan matching stays in cache and tile clones are cheap. The mean hit point is
 * kept as an offset from the cell centre in 1/kMeanScale cell units; counts are 16 bit and
 * halved together (keeping their ratio) when visits would overflow.
 */
struct MapCell {
  static constexpr double kMeanScale = 65534.0;  ///< offset/delta in [-0.5, 0.5] -> [-32767, 32767]
  int16_t mx = 0;        ///< mean hit x offset from the cell centre [cell / kMeanScale]
  int16_t my = 0;        ///< mean hit y offset from the cell centre [cell / kMeanScale]
  uint16_t n = 0;        ///< number of hits
  uint16_t visits = 0;   ///< number of beams that hit or crossed the cell

  /** @brief Hit ratio in [0, 1], or -1 when never observed. */
  double occupancy() const { return visits ? static_cast<double>(n) / visits : -1.0; }

  /** @brief Counts one more visit, halving both counts first if visits would overflow. */
  void addVisit() {
    if (visits == 0xFFFF) {
      n = static_cast<uint16_t>((n + 1) >> 1);
      visits = static_cast<uint16_t>((visits + 1) >> 1);
    }
    visits++;
  }
};

/** @brief An int8 occupancy grid as in nav_msgs/OccupancyGrid (-1 unknown, 0 free, 100 occupied). */
struct OccupancyGrid {
  int width = 0;             ///< cells along x
  int height = 0;            ///< cells along y
  double resolution = 0.0;   ///< [m/cell]
  double origin_x = 0.0;     ///< world x of the corner of cell (0, 0) [m]
  double origin_y = 0.0;     ///< world y of the corner of cell (0, 0) [m]
  std::vector<int8_t> data;  ///< row-major, row 0 at origin_y

  int8_t at(int ix, int iy) const { return data[static_cast<size_t>(iy) * width + ix]; }
};

/**
 * @brief The bounding box of the known cells of @p g plus @p margin cells on every side (clipped
 * to the grid), with the origin moved so that every cell keeps its world coordinates; @p g
 * itself if no cell is known. (slam_node's `crop_map`, slam_offline's written map.)
 */
OccupancyGrid cropToKnown(const OccupancyGrid& g, int margin);

/** @brief Sparse tiled grid map; see the file comment for the sharing semantics. */
class GridMap {
 public:
  static constexpr int kTileBits = 5;
  static constexpr int kTileSize = 1 << kTileBits;  ///< cells per tile side
  static constexpr int kTileMask = kTileSize - 1;

  struct Tile {
    MapCell cells[kTileSize * kTileSize];
  };

  /**
   * @param delta resolution [m/cell], must be > 0
   * @param xmin,ymin,xmax,ymax initial extent [m]; the grid grows beyond it on writes
   */
  GridMap(double delta, double xmin, double ymin, double xmax, double ymax);

  double delta() const { return delta_; }

  /** @brief Index of the cell containing world coordinate @p v [m]. */
  int worldToCell(double v) const {
    // floor() without a libm call (hot in scan matching); valid inside the int range.
    const double s = v * inv_delta_;
    const int i = static_cast<int>(s);
    return i - (s < i);
  }
  /** @brief World coordinate of the centre of cell index @p i [m]. */
  double cellCenter(int i) const { return (i + 0.5) * delta_; }

  /** @brief Cell at (ix, iy), or nullptr if it was never written. */
  const MapCell* cell(int ix, int iy) const {
    const int tx = (ix >> kTileBits) - tx0_, ty = (iy >> kTileBits) - ty0_;
    if (static_cast<unsigned>(tx) >= static_cast<unsigned>(tw_) ||
        static_cast<unsigned>(ty) >= static_cast<unsigned>(th_))
      return nullptr;
    const Tile* t = tiles_[static_cast<size_t>(ty) * tw_ + tx].get();
    if (!t) return nullptr;
    return &t->cells[((iy & kTileMask) << kTileBits) | (ix & kTileMask)];
  }

  /** @brief Tile at tile coordinates (tx, ty), or nullptr. */
  const Tile* tile(int tx, int ty) const {
    tx -= tx0_;
    ty -= ty0_;
    if (static_cast<unsigned>(tx) >= static_cast<unsigned>(tw_) ||
        static_cast<unsigned>(ty) >= static_cast<unsigned>(th_))
      return nullptr;
    return tiles_[static_cast<size_t>(ty) * tw_ + tx].get();
  }

  /** @brief Read accessor that remembers the last tile (scan matching reads clustered cells). */
  class CachedReader {
   public:
    explicit CachedReader(const GridMap& m) : m_(m) {}
    const MapCell* cell(int ix, int iy) {
      const int tx = ix >> kTileBits, ty = iy >> kTileBits;
      if (tx != tx_ || ty != ty_) {
        tx_ = tx;
        ty_ = ty;
        tile_ = m_.tile(tx, ty);
      }
      return tile_ ? &tile_->cells[((iy & kTileMask) << kTileBits) | (ix & kTileMask)] : nullptr;
    }

   private:
    const GridMap& m_;
    int tx_ = 1 << 30, ty_ = 1 << 30;
    const Tile* tile_ = nullptr;
  };

  /** @brief Occupancy of (ix, iy): hit ratio, or -1 if unknown. */
  double occupancy(int ix, int iy) const {
    const MapCell* c = cell(ix, iy);
    return c ? c->occupancy() : -1.0;
  }

  /** @brief World coordinates [m] of the mean hit point of @p c, the cell at (ix, iy). */
  void hitMean(int ix, int iy, const MapCell& c, double* x, double* y) const {
    const double k = delta_ / MapCell::kMeanScale;
    *x = cellCenter(ix) + c.mx * k;
    *y = cellCenter(iy) + c.my * k;
  }

  /** @brief Writable cell (grows the grid, allocates or un-shares the tile as needed). */
  MapCell& mutableCell(int ix, int iy);

  /** @brief Marks (ix, iy) as crossed by a beam (a miss). */
  void updateFree(int ix, int iy) { mutableCell(ix, iy).addVisit(); }

  /** @brief Records a hit of world point (wx, wy) [m] in its cell. */
  void updateHit(double wx, double wy);

  /**
   * @brief Ray-traces one beam (Bresenham, as GMapping's GridLineTraversal): every cell from
   * the origin up to, excluding, the end cell gets a miss; the end cell gets a hit if @p hit.
   * @param ox,oy beam origin [m]; @param ex,ey beam end [m]
   */
  void traceBeam(double ox, double oy, double ex, double ey, bool hit);

  /** @brief Number of tiles this map references (shared or not). */
  size_t tileCount() const;

  /** @brief Tiles referenced by this map and not shared with any other map. */
  size_t uniqueTileCount() const;

  /**
   * @brief Renders the map as an int8 grid: -1 never seen, 100 if hit ratio > @p occ_thresh,
   * else 0. Covers the initial extent and every tile written so far.
   */
  OccupancyGrid toOccupancyGrid(double occ_thresh) const;

  /** @brief Cell bounds [ix0, ix1) x [iy0, iy1) of the rendered grid. */
  void extentCells(int* ix0, int* iy0, int* ix1, int* iy1) const;

 private:
  void ensureTile(int tx, int ty);

  double delta_, inv_delta_;
  int init_ix0_, init_iy0_, init_ix1_, init_iy1_;  // initial extent in cells, [ix0, ix1)
  int tx0_ = 0, ty0_ = 0, tw_ = 0, th_ = 0;        // tile directory, in tile units
  std::vector<std::shared_ptr<Tile>> tiles_;
};

}  // namespace mrslam

#endif  // MRSLAM_CORE_GRID_MAP_H
