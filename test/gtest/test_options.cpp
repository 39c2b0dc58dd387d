#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <stdexcept>
#include <utility>

#include "mrslam/core/options.h"

using mrslam::SlamOptions;

TEST(Options, DefaultsAreSlamGmappings) {
  const SlamOptions o;
  EXPECT_EQ(o.particles, 30);
  EXPECT_DOUBLE_EQ(o.delta, 0.05);
  EXPECT_DOUBLE_EQ(o.xmin, -100.0);
  EXPECT_DOUBLE_EQ(o.ymax, 100.0);
  EXPECT_DOUBLE_EQ(o.maxUrange, 80.0);
  EXPECT_LE(o.maxRange, 0.0);
  EXPECT_DOUBLE_EQ(o.sigma, 0.05);
  EXPECT_EQ(o.kernelSize, 1);
  EXPECT_DOUBLE_EQ(o.lstep, 0.05);
  EXPECT_DOUBLE_EQ(o.astep, 0.05);
  EXPECT_EQ(o.iterations, 5);
  EXPECT_DOUBLE_EQ(o.lsigma, 0.075);
  EXPECT_DOUBLE_EQ(o.ogain, 3.0);
  EXPECT_EQ(o.lskip, 0);
  EXPECT_DOUBLE_EQ(o.minimumScore, 0.0);
  EXPECT_DOUBLE_EQ(o.srr, 0.1);
  EXPECT_DOUBLE_EQ(o.srt, 0.2);
  EXPECT_DOUBLE_EQ(o.str, 0.1);
  EXPECT_DOUBLE_EQ(o.stt, 0.2);
  EXPECT_DOUBLE_EQ(o.linearUpdate, 1.0);
  EXPECT_DOUBLE_EQ(o.angularUpdate, 0.5);
  EXPECT_DOUBLE_EQ(o.temporalUpdate, -1.0);
  EXPECT_DOUBLE_EQ(o.resampleThreshold, 0.5);
  EXPECT_DOUBLE_EQ(o.llsamplerange, 0.01);
  EXPECT_DOUBLE_EQ(o.llsamplestep, 0.01);
  EXPECT_DOUBLE_EQ(o.lasamplerange, 0.005);
  EXPECT_DOUBLE_EQ(o.lasamplestep, 0.005);
  EXPECT_DOUBLE_EQ(o.occ_thresh, 0.25);
  EXPECT_TRUE(o.validate().empty());
}

TEST(Options, ValidationFindsProblems) {
  SlamOptions o;
  o.particles = 0;
  o.delta = -1;
  o.xmax = o.xmin;
  o.maxRange = 10;  // < maxUrange 80
  o.resampleThreshold = 1.5;
  o.occ_thresh = 1.0;
  EXPECT_EQ(o.validate().size(), 6u);
}

TEST(Options, SetByName) {
  SlamOptions o;
  EXPECT_TRUE(o.set("particles", "80"));
  EXPECT_TRUE(o.set("maxUrange", " 16.0 "));
  EXPECT_TRUE(o.set("temporalUpdate", "-1"));
  EXPECT_FALSE(o.set("particles", "3.5"));
  EXPECT_FALSE(o.set("delta", "abc"));
  EXPECT_FALSE(o.set("base_frame", "base_link"));
  EXPECT_EQ(o.particles, 80);
  EXPECT_DOUBLE_EQ(o.maxUrange, 16.0);
  // The filter options beyond slam_gmapping's: off by default, set by true/True/1, garbage refused
  // (the option keeps its value).
  const std::pair<const char*, bool SlamOptions::*> flags[] = {
      {"sample_proposal", &SlamOptions::sample_proposal},
      {"free_cell_check", &SlamOptions::free_cell_check},
      {"proposal_prior", &SlamOptions::proposal_prior},
      {"match_refinement", &SlamOptions::match_refinement},
      {"proposal_at_match", &SlamOptions::proposal_at_match},
  };
  const char* const on[] = {"true", "True", "1"};
  for (size_t i = 0; i < sizeof(flags) / sizeof(flags[0]); ++i) {
    const auto& f = flags[i];
    EXPECT_FALSE(o.*f.second) << f.first;
    EXPECT_FALSE(o.set(f.first, "maybe")) << f.first;
    EXPECT_FALSE(o.*f.second) << f.first;
    EXPECT_TRUE(o.set(f.first, on[i % 3])) << f.first;
    EXPECT_TRUE(o.*f.second) << f.first;
    EXPECT_FALSE(o.set(f.first, "yes please")) << f.first;
    EXPECT_TRUE(o.*f.second) << f.first;
    EXPECT_TRUE(o.set(f.first, "0")) << f.first;
    EXPECT_FALSE(o.*f.second) << f.first;
  }
}

TEST(Options, LoadsFlatYaml) {
  const std::string path = ::testing::TempDir() + "/mrslam_options_test.yaml";
  {
    std::ofstream f(path);
    f << "# slam parameters\n---\nparticles: 12   # count\ndelta: 0.04\nbase_frame: \"robot_0/base_link\"\n\n"
         "srr: 0.01\n";
  }
  SlamOptions o;
  std::map<std::string, std::string> unknown;
  mrslam::loadOptionsFile(path, &o, &unknown);
  EXPECT_EQ(o.particles, 12);
  EXPECT_DOUBLE_EQ(o.delta, 0.04);
  EXPECT_DOUBLE_EQ(o.srr, 0.01);
  ASSERT_EQ(unknown.count("base_frame"), 1u);
  EXPECT_EQ(unknown["base_frame"], "robot_0/base_link");
  {
    std::ofstream f(path);
    f << "particles: many\n";
  }
  EXPECT_THROW(mrslam::loadOptionsFile(path, &o), std::runtime_error);
  EXPECT_THROW(mrslam::loadOptionsFile(path + ".missing", &o), std::runtime_error);
  std::remove(path.c_str());
}

TEST(Options, ShippedConfigLoadsAndValidates) {
  SlamOptions o;
  mrslam::loadOptionsFile(MRSLAM_SOURCE_DIR "/config/slam.yaml", &o);
  EXPECT_TRUE(o.validate().empty());
  EXPECT_EQ(o.particles, 30);
}
