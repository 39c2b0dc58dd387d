#include "mrslam/ros/bag_source.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

#include <nav_msgs/Odometry.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/LaserScan.h>
#include <tf2/buffer_core.h>
#include <tf2/exceptions.h>
#include <tf2_msgs/TFMessage.h>

#include "mrslam/core/odometry_source.h"
#include "mrslam/ros/msg_conversion.h"

namespace mrslam {

namespace {

std::string stripSlash(const std::string& f) { return !f.empty() && f[0] == '/' ? f.substr(1) : f; }

// The frame of @p frames called @p name, or "<prefix>/name"; empty if none or ambiguous.
std::string resolveFrame(const std::set<std::string>& frames, const std::string& name) {
  const std::string n = stripSlash(name);
  if (frames.count(n)) return n;
  std::string found;
  for (const auto& f : frames)
    if (f.size() > n.size() && f.compare(f.size() - n.size(), n.size(), n) == 0 && f[f.size() - n.size() - 1] == '/') {
      if (!found.empty()) return "";
      found = f;
    }
  return found;
}

}  // namespace

struct BagScanSource::Impl {
  rosbag::Bag bag;
  std::unique_ptr<rosbag::View> view;
  rosbag::View::iterator it;
  std::unique_ptr<tf2::BufferCore> tf;
  std::string odom_frame, base_frame;  // tf frames (empty when odometry comes from a topic)
  std::vector<OdomSample> odom;        // Odometry topic samples, sorted by time
  std::map<std::string, std::pair<Pose2, bool>> laser;  // laser frame -> (pose in base, upside down)
  long zero_stamps = 0;

  bool odomAt(double t, Pose2* p) {
    if (!odom_frame.empty()) {
      try {
        *p = toPose2(tf->lookupTransform(odom_frame, base_frame, ros::Time(t)).transform);
        return p->isFinite();
      } catch (const tf2::TransformException&) {
        return false;
      }
    }
    return mrslam::odometryAt(odom, t, 0.1, p);  // a scan up to 0.1 s outside the odometry: hold it
  }

  std::pair<Pose2, bool> laserPose(const std::string& frame, std::vector<std::string>* notes) {
    auto f = laser.find(frame);
    if (f != laser.end()) return f->second;
    std::pair<Pose2, bool> v(Pose2(), false);
    if (tf && !base_frame.empty() && !frame.empty() && frame != base_frame) {
      try {
        const auto t = tf->lookupTransform(base_frame, frame, ros::Time(0));
        v = {toPose2(t.transform), isUpsideDown(t.transform)};
      } catch (const tf2::TransformException&) {
        notes->push_back("no tf " + base_frame + " -> " + frame + ": the laser is taken at the base's origin");
      }
    } else if (base_frame.empty() || !tf) {
      notes->push_back("no base frame known for laser frame " + frame + ": the laser is taken at the base's origin");
    }
    laser[frame] = v;
    return v;
  }
};

bool isRosBag(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  char magic[13] = {0};
  f.read(magic, 12);
  return f && std::string(magic, 12) == "#ROSBAG V2.0";
}

BagScanSource::BagScanSource(const std::string& path, const BagSourceOptions& options) : impl_(new Impl) {
  Impl& m = *impl_;
  try {
    m.bag.open(path, rosbag::bagmode::Read);
  } catch (const std::exception& e) {
    throw std::runtime_error("cannot read bag " + path + ": " + e.what());
  }
  // Topics by type.
  std::vector<std::string> scans, odoms, tfs;
  {
    rosbag::View all(m.bag);
    for (const rosbag::ConnectionInfo* c : all.getConnections()) {
      if (c->datatype == "sensor_msgs/LaserScan") scans.push_back(c->topic);
      if (c->datatype == "nav_msgs/Odometry") odoms.push_back(c->topic);
      if (c->datatype == "tf2_msgs/TFMessage" && (c->topic == "/tf" || c->topic == "/tf_static" || c->topic == "tf" ||
                                                  c->topic == "tf_static"))
        tfs.push_back(c->topic);
    }
  }
  auto unique = [](std::vector<std::string> v) {
    std::sort(v.begin(), v.end());
    v.erase(std::unique(v.begin(), v.end()), v.end());
    return v;
  };
  scans = unique(scans);
  odoms = unique(odoms);
  tfs = unique(tfs);
  std::string scan_topic = options.scan_topic;
  if (scan_topic.empty()) {
    if (scans.size() != 1) {
      std::string list;
      for (const auto& s : scans) list += " " + s;
      throw std::runtime_error(scans.empty() ? "bag " + path + " has no sensor_msgs/LaserScan topic"
                                             : "bag " + path + " has several LaserScan topics (" + list +
                                                   " ); choose one with --scan-topic");
    }
    scan_topic = scans[0];
  } else if (std::find(scans.begin(), scans.end(), scan_topic) == scans.end()) {
    throw std::runtime_error("bag " + path + " has no LaserScan topic " + scan_topic);
  }

  // tf: every transform of the bag into one buffer that covers the whole bag.
  std::set<std::string> frames;
  std::set<std::pair<std::string, std::string>> dynamic_edges;
  if (!tfs.empty()) {
    rosbag::View tv(m.bag, rosbag::TopicQuery(tfs));
    const double span = (tv.getEndTime() - tv.getBeginTime()).toSec();
    m.tf.reset(new tf2::BufferCore(ros::Duration(std::max(10.0, span + 10.0))));
    for (const rosbag::MessageInstance& mi : tv) {
      auto msg = mi.instantiate<tf2_msgs::TFMessage>();
      if (!msg) continue;
      const bool is_static = mi.getTopic().find("tf_static") != std::string::npos;
      for (auto t : msg->transforms) {
        t.header.frame_id = stripSlash(t.header.frame_id);
        t.child_frame_id = stripSlash(t.child_frame_id);
        frames.insert(t.header.frame_id);
        frames.insert(t.child_frame_id);
        if (!is_static) dynamic_edges.insert({t.header.frame_id, t.child_frame_id});
        m.tf->setTransform(t, "bag", is_static);
      }
    }
  }
  std::string odom_frame = resolveFrame(frames, options.odom_frame);
  std::string base_frame = resolveFrame(frames, options.base_frame);
  if ((odom_frame.empty() || base_frame.empty()) && dynamic_edges.size() == 1) {
    odom_frame = dynamic_edges.begin()->first;  // the bag's only moving transform is the odometry
    base_frame = dynamic_edges.begin()->second;
  }
  std::ostringstream desc;
  desc << "bag " << path << ": scans from " << scan_topic;
  if (m.tf && !odom_frame.empty() && !base_frame.empty() && m.tf->canTransform(odom_frame, base_frame, ros::Time(0))) {
    m.odom_frame = odom_frame;
    m.base_frame = base_frame;
    desc << ", odometry from tf " << odom_frame << " -> " << base_frame;
  } else {
    std::string odom_topic = options.odom_topic;
    if (odom_topic.empty()) {
      if (odoms.size() != 1)
        throw std::runtime_error("bag " + path + " has no tf " + options.odom_frame + " -> " + options.base_frame +
                                 (odoms.empty() ? " and no nav_msgs/Odometry topic: no odometry"
                                                : " and several Odometry topics; choose one with --odom-topic"));
      odom_topic = odoms[0];
    }
    rosbag::View ov(m.bag, rosbag::TopicQuery(odom_topic));
    for (const rosbag::MessageInstance& mi : ov) {
      auto msg = mi.instantiate<nav_msgs::Odometry>();
      if (!msg) continue;
      geometry_msgs::Transform t;
      t.translation.x = msg->pose.pose.position.x;
      t.translation.y = msg->pose.pose.position.y;
      t.rotation = msg->pose.pose.orientation;
      const double st = msg->header.stamp.isZero() ? mi.getTime().toSec() : msg->header.stamp.toSec();
      m.odom.push_back({st, toPose2(t)});
    }
    if (m.odom.empty()) throw std::runtime_error("bag " + path + ": Odometry topic " + odom_topic + " is empty");
    mrslam::sortByStamp(&m.odom);
    m.base_frame = base_frame;  // may be empty: then the laser is taken at the base's origin
    desc << ", odometry from " << odom_topic;
  }
  description_ = desc.str();
  m.view.reset(new rosbag::View(m.bag, rosbag::TopicQuery(scan_topic)));
  m.it = m.view->begin();
}

BagScanSource::~BagScanSource() = default;

size_t BagScanSource::scanMessages() const { return impl_->view->size(); }

bool BagScanSource::next(CarmenRecord* rec) {
  Impl& m = *impl_;
  while (m.it != m.view->end()) {
    const rosbag::MessageInstance& mi = *m.it;
    auto msg = mi.instantiate<sensor_msgs::LaserScan>();
    ++m.it;
    if (!msg) continue;
    LaserScan scan = fromRos(*msg);
    if (msg->header.stamp.isZero()) {
      scan.stamp = mi.getTime().toSec();
      if (m.zero_stamps++ == 0) notes_.push_back("scans with a zero header stamp get the bag's receive time");
    }
    Pose2 odom;
    if (!m.odomAt(scan.stamp, &odom)) {
      skipped_++;
      continue;
    }
    const auto lp = m.laserPose(stripSlash(msg->header.frame_id), &notes_);
    if (lp.second) mirrorBeams(&scan);
    rec->type = CarmenRecord::Type::kLaser;
    rec->stamp = scan.stamp;
    rec->odom = odom;
    rec->laser_pose = odom.oplus(lp.first);
    rec->scan = std::move(scan);
    rec->tag = "ROSBAG";
    return true;
  }
  return false;
}

}  // namespace mrslam
