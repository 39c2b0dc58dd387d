/**
 * @file slam_node.cpp
 * @brief slam_node: the ROS wrapper of the mrslam RBPF core, slam_gmapping-compatible.
 *
 * Subscribes `scan` (sensor_msgs/LaserScan; the per-robot launch remaps it to
 * `scan_filtered`), reads odometry from tf `odom_frame -> base_frame` at each scan's stamp
 * (a tf2_ros::MessageFilter holds scans until that transform exists) and the laser mounting
 * from tf `base_frame -> <scan frame>`. Publishes `map` and `map_metadata` (latched, at most
 * every `map_update_interval` s), `~entropy` (std_msgs/Float64), tf `map_frame -> odom_frame`
 * (every `transform_publish_period` s), and serves `dynamic_map` (nav_msgs/GetMap).
 * A filter that loses track (TrackMonitor: sustained low match scores, a collapsed Neff or depletion) is
 * reported with ROS_WARN when it starts and when tracking resumes; so is a map conflict
 * (MapConflictMonitor: many beams through the map's walls, a loop closed with a large error).
 * Parameter names and defaults are slam_gmapping's; `crop_map` (default true) publishes only the
 * bounding box of the known cells (plus 10 cells) instead of the whole xmin..xmax extent.
 * `odom_gap_max` (default 1 s): the node watches the stamps of `odom_frame -> base_frame` on /tf;
 * a scan that falls in a longer gap between two of them (tf2 would interpolate its odometry
 * across the gap) is skipped, and the gap is logged once.
 */
#include <algorithm>
#include <atomic>
#include <cmath>
#include <deque>
#include <memory>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <geometry_msgs/TransformStamped.h>
#include <message_filters/subscriber.h>
#include <nav_msgs/GetMap.h>
#include <nav_msgs/MapMetaData.h>
#include <nav_msgs/OccupancyGrid.h>
#include <ros/callback_queue.h>
#include <ros/ros.h>
#include <sensor_msgs/LaserScan.h>
#include <std_msgs/Float64.h>
#include <tf2_msgs/TFMessage.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/message_filter.h>
#include <tf2_ros/transform_broadcaster.h>
#include <tf2_ros/transform_listener.h>

#include "mrslam/core/options.h"
#include "mrslam/core/rbpf_slam.h"
#include "mrslam/core/track_monitor.h"
#include "mrslam/ros/msg_conversion.h"

namespace mrslam {

namespace {

// slam_gmapping's parameter names, mapped 1:1 onto SlamOptions.
const char* const kCoreParams[] = {
    "particles", "delta", "xmin", "ymin", "xmax", "ymax", "maxUrange", "maxRange", "sigma",
    "kernelSize", "lstep", "astep", "iterations", "lsigma", "ogain", "lskip", "minimumScore",
    "srr", "srt", "str", "stt", "linearUpdate", "angularUpdate", "temporalUpdate",
    "resampleThreshold", "llsamplerange", "llsamplestep", "lasamplerange", "lasamplestep",
    "occ_thresh", "threads", "seed", "sample_proposal", "free_cell_check", "proposal_prior", "proposal_at_match",
    "match_refinement", "wide_search", "wide_search_ratio", "wide_search_range", "wide_search_angle",
    "calibrate_odometry", "calibrate_motion", "odometry_calibration_prior"};

std::string xmlToString(XmlRpc::XmlRpcValue& v) {
  std::ostringstream os;
  os.precision(17);
  switch (v.getType()) {
    case XmlRpc::XmlRpcValue::TypeInt: os << static_cast<int>(v); break;
    case XmlRpc::XmlRpcValue::TypeDouble: os << static_cast<double>(v); break;
    case XmlRpc::XmlRpcValue::TypeBoolean: os << (static_cast<bool>(v) ? 1 : 0); break;
    case XmlRpc::XmlRpcValue::TypeString: os << static_cast<std::string>(v); break;
    default: return "";
  }
  return os.str();
}

}  // namespace

class SlamNode {
 public:
  // 30 s of tf (tf2's default is 10 s): scans queued while an expensive update runs must still
  // find their odometry
  SlamNode() : nh_(), pnh_("~"), tf_buffer_(ros::Duration(30.0)), tf_listener_(tf_buffer_) {}

  bool init() {
    if (!readParameters()) return false;
    try {
      slam_ = std::make_unique<RbpfSlam>(options_);
    } catch (const std::exception& e) {
      ROS_FATAL("slam_node: bad parameters: %s", e.what());
      return false;
    }
    slam_->setLogCallback([](LogLevel level, const std::string& msg) {
      switch (level) {
        case LogLevel::kDebug: ROS_DEBUG("slam_node: %s", msg.c_str()); break;
        case LogLevel::kInfo: ROS_INFO("slam_node: %s", msg.c_str()); break;
        case LogLevel::kWarn: ROS_WARN_THROTTLE(5.0, "slam_node: %s", msg.c_str()); break;
        case LogLevel::kError: ROS_ERROR_THROTTLE(5.0, "slam_node: %s", msg.c_str()); break;
      }
    });
    map_pub_ = nh_.advertise<nav_msgs::OccupancyGrid>("map", 1, true);
    meta_pub_ = nh_.advertise<nav_msgs::MapMetaData>("map_metadata", 1, true);
    entropy_pub_ = pnh_.advertise<std_msgs::Float64>("entropy", 1, true);
    map_srv_ = nh_.advertiseService("dynamic_map", &SlamNode::onMapRequest, this);
    // Deep queues: the updates come in bursts (every angularUpdate of a turn), and a scan dropped
    // because an update was running makes the next increment larger; cheap scans catch up.
    scan_sub_ = std::make_unique<message_filters::Subscriber<sensor_msgs::LaserScan>>(
        nh_, "scan", scan_queue_size_);
    scan_filter_ = std::make_unique<tf2_ros::MessageFilter<sensor_msgs::LaserScan>>(
        *scan_sub_, tf_buffer_, odom_frame_, scan_queue_size_, nh_);
    scan_filter_->registerCallback(
        [this](const sensor_msgs::LaserScan::ConstPtr& msg) { onScan(msg); });
    if (odom_gap_max_ > 0) {
      // the same topic tf2_ros::TransformListener reads; only the odometry stamps are kept
      // on its own queue and thread, so that a long update never drops odometry stamps
      ros::NodeHandle tf_nh;
      tf_nh.setCallbackQueue(&tf_queue_);
      tf_sub_ = tf_nh.subscribe<tf2_msgs::TFMessage>(
          "/tf", 1000, [this](const tf2_msgs::TFMessage::ConstPtr& m) { onTf(m); });
      tf_spinner_ = std::make_unique<ros::AsyncSpinner>(1, &tf_queue_);
      tf_spinner_->start();
    }
    if (transform_publish_period_ > 0) {
      tf_thread_ = std::thread([this] { publishLoop(); });
    }
    ROS_INFO("slam_node: %d particles, %.3f m/cell; frames %s -> %s -> %s; scans on %s",
             options_.particles, options_.delta, map_frame_.c_str(), odom_frame_.c_str(),
             base_frame_.c_str(), nh_.resolveName("scan").c_str());
    return true;
  }

  ~SlamNode() {
    done_ = true;
    if (tf_thread_.joinable()) tf_thread_.join();
  }

 private:
  bool readParameters() {
    for (const char* name : kCoreParams) {
      XmlRpc::XmlRpcValue v;
      if (!pnh_.getParam(name, v)) continue;
      const std::string s = xmlToString(v);
      if (s.empty() || !options_.set(name, s)) {
        ROS_FATAL("slam_node: parameter ~%s has a bad value '%s'", name, s.c_str());
        return false;
      }
    }
    const auto problems = options_.validate();
    if (!problems.empty()) {
      for (const auto& p : problems) ROS_FATAL("slam_node: %s", p.c_str());
      return false;
    }
    pnh_.param<std::string>("base_frame", base_frame_, "base_link");
    pnh_.param<std::string>("odom_frame", odom_frame_, "odom");
    pnh_.param<std::string>("map_frame", map_frame_, "map");
    pnh_.param("map_update_interval", map_update_interval_, 5.0);
    pnh_.param("transform_publish_period", transform_publish_period_, 0.05);
    pnh_.param("tf_delay", tf_delay_, transform_publish_period_);
    pnh_.param("throttle_scans", throttle_scans_, 1);
    // mrslam extension: publish only the known part of the map (slam_gmapping: the whole extent)
    pnh_.param("crop_map", crop_map_, true);
    // mrslam extension: scans inside a longer gap of the odometry tf are skipped (<= 0: off)
    pnh_.param("odom_gap_max", odom_gap_max_, 1.0);
    // mrslam extension: scans waiting for processing (slam_gmapping: 5)
    pnh_.param("scan_queue_size", scan_queue_size_, 50);
    if (scan_queue_size_ < 1) scan_queue_size_ = 1;
    if (throttle_scans_ < 1) {
      ROS_WARN("slam_node: throttle_scans %d < 1, using 1", throttle_scans_);
      throttle_scans_ = 1;
    }
    for (std::string* f : {&base_frame_, &odom_frame_, &map_frame_}) {
      if (!f->empty() && (*f)[0] == '/') f->erase(0, 1);  // tf2 frame ids never start with '/'
    }
    return true;
  }

  bool laserMounting(const sensor_msgs::LaserScan& scan) {
    try {
      const auto t = tf_buffer_.lookupTransform(base_frame_, scan.header.frame_id, ros::Time(0),
                                                ros::Duration(0.5));
      if (isUpsideDown(t.transform)) {
        ROS_WARN("slam_node: laser %s is mounted upside down; its beams are mirrored",
                 scan.header.frame_id.c_str());
        upside_down_ = true;
      }
      Pose2 p = toPose2(t.transform);
      slam_->setLaserPose(p);
      laser_frame_ = scan.header.frame_id;
      ROS_INFO("slam_node: laser %s at (%.3f, %.3f, %.1f deg) in %s", laser_frame_.c_str(), p.x, p.y,
               p.theta * 180.0 / M_PI, base_frame_.c_str());
      return true;
    } catch (const tf2::TransformException& e) {
      ROS_WARN_THROTTLE(5.0, "slam_node: no transform %s -> %s yet (%s); skipping the scan",
                        base_frame_.c_str(), scan.header.frame_id.c_str(), e.what());
      return false;
    }
  }

  static bool sameFrame(const std::string& a, const std::string& b) {
    const size_t i = (!a.empty() && a[0] == '/') ? 1 : 0, j = (!b.empty() && b[0] == '/') ? 1 : 0;
    return a.compare(i, std::string::npos, b, j, std::string::npos) == 0;
  }

  /** Records the stamps of odom_frame -> base_frame (sorted; cleared when time jumps back). */
  void onTf(const tf2_msgs::TFMessage::ConstPtr& msg) {
    for (const auto& t : msg->transforms) {
      if (!sameFrame(t.child_frame_id, base_frame_) || !sameFrame(t.header.frame_id, odom_frame_)) continue;
      std::lock_guard<std::mutex> lk(odom_mutex_);
      const ros::Time& st = t.header.stamp;
      if (!odom_stamps_.empty() && st < odom_stamps_.back()) {
        if ((odom_stamps_.back() - st).toSec() > 5.0) {
          odom_stamps_.clear();  // a bag restarted or the clock was reset
        } else {
          odom_stamps_.insert(std::upper_bound(odom_stamps_.begin(), odom_stamps_.end(), st), st);
          continue;
        }
      }
      odom_stamps_.push_back(st);
      while (odom_stamps_.size() > 2 && (odom_stamps_.back() - odom_stamps_.front()).toSec() > 120.0) {
        odom_stamps_.pop_front();
      }
    }
  }

  /** True (and logged once per gap) if the odometry at `stamp` would be interpolated across a gap. */
  bool inOdometryGap(const ros::Time& stamp) {
    if (odom_gap_max_ <= 0) return false;
    ros::Time before, after;
    {
      std::lock_guard<std::mutex> lk(odom_mutex_);
      const auto it = std::lower_bound(odom_stamps_.begin(), odom_stamps_.end(), stamp);
      if (it == odom_stamps_.end() || it == odom_stamps_.begin() || *it == stamp) return false;
      after = *it;
      before = *(it - 1);
    }
    if ((after - before).toSec() <= odom_gap_max_) return false;
    if (before != last_gap_start_) {
      last_gap_start_ = before;
      ROS_WARN("slam_node: no odometry %s -> %s between t=%.3f and t=%.3f (a %.1f s gap in tf, "
               "odom_gap_max %.1f s): scans in the gap are skipped (their odometry would be "
               "interpolated across it); mapping goes on after it",
               odom_frame_.c_str(), base_frame_.c_str(), before.toSec(), after.toSec(),
               (after - before).toSec(), odom_gap_max_);
    }
    return true;
  }

  void onScan(const sensor_msgs::LaserScan::ConstPtr& msg) {
    if (++scan_count_ % throttle_scans_ != 0) return;
    if (laser_frame_.empty() && !laserMounting(*msg)) return;
    if (msg->header.frame_id != laser_frame_) {
      ROS_WARN_THROTTLE(5.0, "slam_node: scan frame changed from %s to %s; ignoring such scans",
                        laser_frame_.c_str(), msg->header.frame_id.c_str());
      return;
    }
    if (inOdometryGap(msg->header.stamp)) return;
    Pose2 odom;
    try {
      odom = toPose2(tf_buffer_.lookupTransform(odom_frame_, base_frame_, msg->header.stamp).transform);
    } catch (const tf2::TransformException& e) {
      ROS_WARN_THROTTLE(5.0, "slam_node: no odometry %s -> %s at the scan's time (%s); skipping it",
                        odom_frame_.c_str(), base_frame_.c_str(), e.what());
      return;
    }
    LaserScan scan = fromRos(*msg);
    if (upside_down_) mirrorBeams(&scan);
    if (msg->header.stamp < last_stamp_) {
      ROS_WARN("slam_node: scan stamped %.3f after one at %.3f (a bag restarted, or scans delivered "
               "out of order); keeping the map, scans are ignored until time passes %.3f",
               msg->header.stamp.toSec(),
               last_stamp_.toSec(), last_stamp_.toSec());
    }
    const ScanResult r = slam_->processScan(scan, odom);
    if (r.status == ScanStatus::kRejectedTimeBackwards || r.status == ScanStatus::kRejectedEmpty ||
        r.status == ScanStatus::kRejectedBadGeometry || r.status == ScanStatus::kRejectedBadOdometry) {
      ROS_WARN_THROTTLE(5.0, "slam_node: scan rejected (%s)", toString(r.status));
      return;
    }
    last_stamp_ = std::max(last_stamp_, msg->header.stamp);
    {
      std::lock_guard<std::mutex> lk(tf_mutex_);
      map_to_odom_ = slam_->mapToOdom();
    }
    std::string reason;
    if (conflicts_.feed(r, &reason, msg->header.stamp.toSec()))
      ROS_WARN("slam_node: map conflict at t=%.3f: %s", msg->header.stamp.toSec(), reason.c_str());
    if (monitor_.feed(r, options_.particles, &reason, msg->header.stamp.toSec())) {
      ROS_WARN("slam_node: LOST TRACK at t=%.3f: %s; the map may be corrupt from here on",
               msg->header.stamp.toSec(), reason.c_str());
    } else if (monitor_.justRecovered()) {
      ROS_WARN("slam_node: tracking again at t=%.3f (lost-track episode %d ended)", msg->header.stamp.toSec(),
               monitor_.episodes());
    }
    if (r.status == ScanStatus::kUpdated || r.status == ScanStatus::kInitialized) {
      std_msgs::Float64 ent;
      ent.data = slam_->weightEntropy();
      entropy_pub_.publish(ent);
      ROS_DEBUG("slam_node: update %lu, Neff %.1f, score ratio %.2f%s",
                static_cast<unsigned long>(slam_->updates()), r.neff, r.score_ratio,
                r.resampled ? ", resampled" : "");
      if (!got_map_ || (msg->header.stamp - last_map_update_).toSec() >= map_update_interval_) {
        publishMap(msg->header.stamp);
      }
    }
  }

  void publishMap(const ros::Time& stamp) {
    const OccupancyGrid grid = crop_map_ ? cropToKnown(slam_->map(), 10) : slam_->map();
    std::lock_guard<std::mutex> lk(map_mutex_);
    toRos(grid, &map_msg_);
    map_msg_.header.stamp = stamp;
    map_msg_.header.frame_id = map_frame_;
    // map_server's "when the map was loaded": here the stamp of the scan this map began with,
    // kept for the whole run, so a restarted node (a new map, a new map frame) is told apart
    // from an update (mrslam.relay.MapStart)
    if (!got_map_) map_began_ = stamp;
    map_msg_.info.map_load_time = map_began_;
    map_pub_.publish(map_msg_);
    meta_pub_.publish(map_msg_.info);
    got_map_ = true;
    last_map_update_ = stamp;
  }

  bool onMapRequest(nav_msgs::GetMap::Request&, nav_msgs::GetMap::Response& res) {
    std::lock_guard<std::mutex> lk(map_mutex_);
    if (!got_map_) return false;
    res.map = map_msg_;
    return true;
  }

  void publishLoop() {
    ros::WallRate rate(1.0 / transform_publish_period_);
    ros::Time last_tf_stamp;
    while (!done_ && ros::ok()) {
      Pose2 m2o;  // identity until the first scan: the map frame starts at the odom origin
      {
        std::lock_guard<std::mutex> lk(tf_mutex_);
        m2o = map_to_odom_;
      }
      geometry_msgs::TransformStamped t;
      t.header.stamp = ros::Time::now() + ros::Duration(tf_delay_);
      t.header.frame_id = map_frame_;
      t.child_frame_id = odom_frame_;
      t.transform = toTransform(m2o);
      // with sim time the clock may not have moved since the last send: tf2 would drop a repeat
      if (!t.header.stamp.isZero() && t.header.stamp != last_tf_stamp) {
        tf_broadcaster_.sendTransform(t);
        last_tf_stamp = t.header.stamp;
      }
      rate.sleep();
    }
  }

  ros::NodeHandle nh_, pnh_;
  tf2_ros::Buffer tf_buffer_;
  tf2_ros::TransformListener tf_listener_;
  tf2_ros::TransformBroadcaster tf_broadcaster_;
  std::unique_ptr<message_filters::Subscriber<sensor_msgs::LaserScan>> scan_sub_;
  std::unique_ptr<tf2_ros::MessageFilter<sensor_msgs::LaserScan>> scan_filter_;
  ros::Publisher map_pub_, meta_pub_, entropy_pub_;
  ros::ServiceServer map_srv_;

  SlamOptions options_;
  std::unique_ptr<RbpfSlam> slam_;
  std::string base_frame_, odom_frame_, map_frame_, laser_frame_;
  double map_update_interval_ = 5.0, transform_publish_period_ = 0.05, tf_delay_ = 0.05;
  int throttle_scans_ = 1;
  bool crop_map_ = true;
  double odom_gap_max_ = 1.0;
  std::mutex odom_mutex_;
  std::deque<ros::Time> odom_stamps_;
  ros::Time last_gap_start_;
  ros::CallbackQueue tf_queue_;  // before tf_sub_ and tf_spinner_: destroyed after them
  ros::Subscriber tf_sub_;
  std::unique_ptr<ros::AsyncSpinner> tf_spinner_;
  int scan_queue_size_ = 50;
  uint64_t scan_count_ = 0;
  bool upside_down_ = false;
  TrackMonitor monitor_;
  MapConflictMonitor conflicts_;  // warnings only: a loop closed with a large error
  ros::Time last_stamp_, last_map_update_;
  bool got_map_ = false;
  ros::Time map_began_;  // stamp of the first scan of this map

  std::mutex tf_mutex_, map_mutex_;
  Pose2 map_to_odom_;
  nav_msgs::OccupancyGrid map_msg_;
  std::thread tf_thread_;
  std::atomic<bool> done_{false};
};

}  // namespace mrslam

int main(int argc, char** argv) {
  ros::init(argc, argv, "slam_node");
  mrslam::SlamNode node;
  if (!node.init()) return 1;
  ros::spin();
  return 0;
}
