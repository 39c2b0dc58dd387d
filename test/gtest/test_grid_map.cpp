#include <gtest/gtest.h>

#include "mrslam/core/grid_map.h"

using mrslam::GridMap;

TEST(GridMap, UnknownUntilWritten) {
  GridMap m(0.05, -1, -1, 1, 1);
  EXPECT_EQ(m.cell(0, 0), nullptr);
  EXPECT_DOUBLE_EQ(m.occupancy(3, -7), -1.0);
  EXPECT_EQ(m.tileCount(), 0u);
}

TEST(GridMap, WorldToCellAndBorders) {
  GridMap m(0.1, -1, -1, 1, 1);
  EXPECT_EQ(m.worldToCell(0.0), 0);
  EXPECT_EQ(m.worldToCell(0.0999), 0);
  EXPECT_EQ(m.worldToCell(0.1), 1);
  EXPECT_EQ(m.worldToCell(-0.0001), -1);
  EXPECT_EQ(m.worldToCell(-0.1), -1);
  EXPECT_NEAR(m.cellCenter(-1), -0.05, 1e-12);
}

TEST(GridMap, CopySharesTilesAndClonesOnWrite) {
  GridMap a(0.05, -5, -5, 5, 5);
  for (int i = -100; i < 100; ++i) a.updateFree(i, 0);
  const size_t tiles = a.tileCount();
  ASSERT_GT(tiles, 2u);
  GridMap b = a;
  EXPECT_EQ(b.tileCount(), tiles);
  EXPECT_EQ(a.uniqueTileCount(), 0u);
  b.updateHit(0.01, 0.01);
  // Exactly one tile was cloned, and the original did not see the write.
  EXPECT_EQ(b.uniqueTileCount(), 1u);
  EXPECT_EQ(a.uniqueTileCount(), 1u);
  EXPECT_EQ(a.cell(0, 0)->n, 0u);
  EXPECT_EQ(b.cell(0, 0)->n, 1u);
  EXPECT_EQ(b.cell(0, 0)->visits, 2u);
}

TEST(GridMap, GrowsBeyondInitialExtent) {
  GridMap m(0.05, -1, -1, 1, 1);
  m.updateHit(50.0, -30.0);
  m.updateHit(-70.0, 40.0);
  EXPECT_EQ(m.cell(m.worldToCell(50.0), m.worldToCell(-30.0))->n, 1u);
  EXPECT_EQ(m.cell(m.worldToCell(-70.0), m.worldToCell(40.0))->n, 1u);
  const auto g = m.toOccupancyGrid(0.25);
  EXPECT_LE(g.origin_x, -70.0);
  EXPECT_LE(g.origin_y, -30.0);
  EXPECT_GE(g.origin_x + g.width * g.resolution, 50.0);
  EXPECT_GE(g.origin_y + g.height * g.resolution, 40.0);
}

TEST(GridMap, TraceBeamMarksFreeThenHit) {
  GridMap m(0.1, -2, -2, 2, 2);
  m.traceBeam(0.05, 0.05, 1.05, 0.05, true);  // along +x, from cell 0 to cell 10
  for (int i = 0; i < 10; ++i) {
    ASSERT_NE(m.cell(i, 0), nullptr) << i;
    EXPECT_EQ(m.cell(i, 0)->visits, 1u);
    EXPECT_EQ(m.cell(i, 0)->n, 0u);
  }
  EXPECT_EQ(m.cell(10, 0)->n, 1u);
  EXPECT_EQ(m.cell(10, 0)->visits, 1u);
  EXPECT_DOUBLE_EQ(m.occupancy(11, 0), -1.0);
  // A beam without hit (no return) only clears.
  m.traceBeam(0.05, 0.05, 0.05, -1.05, false);
  EXPECT_DOUBLE_EQ(m.occupancy(0, -11), -1.0);
  EXPECT_EQ(m.cell(0, -5)->visits, 1u);
}

TEST(GridMap, DiagonalBeamIsConnected) {
  GridMap m(0.1, -2, -2, 2, 2);
  m.traceBeam(0.05, 0.05, 0.75, 0.35, true);
  int visited = 0;
  for (int x = 0; x <= 7; ++x)
    for (int y = 0; y <= 3; ++y)
      if (m.cell(x, y) && m.cell(x, y)->visits) ++visited;
  EXPECT_EQ(visited, 8);  // Bresenham: one cell per column
  EXPECT_EQ(m.cell(7, 3)->n, 1u);
}

TEST(GridMap, OccupancyGridValuesAndLayout) {
  GridMap m(0.5, 0, 0, 2, 1);  // 4 x 2 cells
  m.updateHit(0.25, 0.25);     // cell (0,0) occupied
  m.updateFree(1, 0);          // free
  m.updateFree(3, 1);
  m.updateFree(2, 0);
  m.updateHit(1.25, 0.25);  // cell (2,0): 1 hit / 2 visits = 0.5 > 0.25
  const auto g = m.toOccupancyGrid(0.25);
  ASSERT_EQ(g.resolution, 0.5);
  ASSERT_GE(g.width, 4);
  ASSERT_GE(g.height, 2);
  const int ox = static_cast<int>(std::lround(-g.origin_x / 0.5));
  const int oy = static_cast<int>(std::lround(-g.origin_y / 0.5));
  EXPECT_EQ(g.at(ox + 0, oy + 0), 100);
  EXPECT_EQ(g.at(ox + 1, oy + 0), 0);
  EXPECT_EQ(g.at(ox + 2, oy + 0), 100);
  EXPECT_EQ(g.at(ox + 3, oy + 1), 0);
  EXPECT_EQ(g.at(ox + 0, oy + 1), -1);
  // Row-major with row 0 at origin_y.
  EXPECT_EQ(g.data[static_cast<size_t>(oy + 1) * g.width + ox + 3], 0);
}

TEST(GridMap, HitMeanIsStored) {
  GridMap m(0.1, -1, -1, 1, 1);
  m.updateHit(0.02, 0.07);
  m.updateHit(0.04, 0.09);
  const auto* c = m.cell(0, 0);
  double x, y;
  m.hitMean(0, 0, *c, &x, &y);
  EXPECT_NEAR(x, 0.03, 1e-5);
  EXPECT_NEAR(y, 0.08, 1e-5);
  EXPECT_EQ(sizeof(mrslam::MapCell), 8u);
}

TEST(GridMap, CountsSaturateKeepingTheirRatio) {
  GridMap m(0.1, -1, -1, 1, 1);
  for (int i = 0; i < 70000; ++i) {
    if (i % 4 == 0)
      m.updateHit(0.05, 0.05);
    else
      m.updateFree(0, 0);
  }
  const auto* c = m.cell(0, 0);
  EXPECT_LT(c->visits, 65536u);
  EXPECT_GT(c->visits, 30000u);
  EXPECT_NEAR(c->occupancy(), 0.25, 0.01);
}

TEST(OccupancyGridCrop, KeepsKnownCellsAtTheirWorldCoordinates) {
  mrslam::OccupancyGrid g;
  g.width = 40;
  g.height = 30;
  g.resolution = 0.05;
  g.origin_x = -1.0;
  g.origin_y = 2.0;
  g.data.assign(static_cast<size_t>(g.width) * g.height, -1);
  g.data[static_cast<size_t>(10) * g.width + 12] = 100;  // cell (12, 10)
  g.data[static_cast<size_t>(14) * g.width + 20] = 0;    // cell (20, 14)
  const mrslam::OccupancyGrid c = mrslam::cropToKnown(g, 3);
  EXPECT_EQ(c.width, 20 - 12 + 1 + 6);
  EXPECT_EQ(c.height, 14 - 10 + 1 + 6);
  EXPECT_DOUBLE_EQ(c.origin_x, -1.0 + 9 * 0.05);
  EXPECT_DOUBLE_EQ(c.origin_y, 2.0 + 7 * 0.05);
  EXPECT_EQ(c.at(3, 3), 100);
  EXPECT_EQ(c.at(11, 7), 0);
  // clipped at the grid's edge, and an unknown grid is returned whole
  EXPECT_EQ(mrslam::cropToKnown(g, 50).width, g.width);
  mrslam::OccupancyGrid u = g;
  u.data.assign(u.data.size(), -1);
  EXPECT_EQ(mrslam::cropToKnown(u, 3).width, g.width);
}
