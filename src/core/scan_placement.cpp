#include "mrslam/core/scan_placement.h"

#include <algorithm>
#include <cmath>

#include "mrslam/core/motion_model.h"
#include "mrslam/core/rbpf_slam.h"

namespace mrslam {

std::vector<Pose2> placeScans(const std::vector<Pose2>& odom, const std::unordered_map<uint64_t, Pose2>& corrected,
                              const SlamOptions& opt, Placement mode, std::vector<double>* sigma_xy,
                              std::vector<double>* sigma_theta,
                              const std::unordered_map<uint64_t, OdometryCalibration>* calibration) {
  const MotionModel motion(opt.srr, opt.srt, opt.str, opt.stt);
  const long n = static_cast<long>(odom.size());
  std::vector<Pose2> out(n);
  std::vector<double> vt(n, 0.0), vr(n, 0.0);  // variance added by the step from scan i-1 to i
  for (long i = 1; i < n; ++i)
    if (odom[i].isFinite() && odom[i - 1].isFinite()) {
      const Pose2 sd = motion.sigmas(odom[i].ominus(odom[i - 1]));
      vt[i] = sd.x * sd.x + sd.y * sd.y;
      vr[i] = sd.theta * sd.theta;
    }
  std::vector<double> st(n, 0.0), sr(n, 0.0);
  long a = -1;  // previous corrected scan
  for (long i = 0; i <= n; ++i) {
    auto it = i < n ? corrected.find(static_cast<uint64_t>(i)) : corrected.end();
    if (i < n && it == corrected.end()) continue;
    const long b = i < n ? i : -1;  // next corrected scan (-1: none)
    const long end = b >= 0 ? b : n;
    double tt = 0.0, tr = 0.0;  // variance accumulated over the whole interval
    for (long j = a + 1; j <= std::min(end, n - 1); ++j) {
      tt += vt[j];
      tr += vr[j];
    }
    const bool both = a >= 0 && b >= 0 && mode == Placement::kSmooth;
    double at = 0.0, ar = 0.0;  // variance accumulated since a
    Pose2 last = a >= 0 ? out[a] : Pose2();
    const OdometryCalibration* cal = nullptr;
    if (calibration && a >= 0) {
      const auto c = calibration->find(static_cast<uint64_t>(a));
      if (c != calibration->end()) cal = &c->second;
    }
    // With a calibration, the odometry since a (resp. to b) is calibrated as one increment: the
    // model was learnt on whole update-to-update increments. (Calibrating scan step by scan step
    // and chaining, as the filter moves its particles, placed Intel's scans worse: 0.0378 against
    // 0.0347 m, seed 0.)
    // An increment spanning an odometry reset is not calibrated.
    auto inc = [cal](const Pose2& d) {
      return cal && std::hypot(d.x, d.y) <= RbpfSlam::kOdometryResetJump ? cal->apply(d) : d;
    };
    for (long j = a + 1; j < end; ++j) {
      at += vt[j];
      ar += vr[j];
      const Pose2& o = odom[j];
      if (!o.isFinite()) {
        out[j] = last;
        continue;
      }
      if (a < 0 || !odom[a].isFinite()) {  // before initialisation the map frame is the odometry frame
        out[j] = last = o;
        continue;
      }
      const Pose2 f = out[a].oplus(inc(o.ominus(odom[a])));
      st[j] = std::sqrt(at);
      sr[j] = std::sqrt(ar);
      if (!both || !odom[b].isFinite()) {
        out[j] = last = f;
        continue;
      }
      // Backwards from b: the calibrated forward increment j -> b, inverted (the model was learnt
      // on forward increments).
      const Pose2 bk = cal ? it->second.oplus(Pose2().ominus(inc(odom[b].ominus(o)))) : it->second.oplus(o.ominus(odom[b]));
      // Weight of the backward estimate: the forward variance's share (inverse-variance weighting).
      const double wt = tt > 0.0 ? at / tt : 0.5, wr = tr > 0.0 ? ar / tr : 0.5;
      out[j] = last = Pose2((1.0 - wt) * f.x + wt * bk.x, (1.0 - wt) * f.y + wt * bk.y,
                            normalizeAngle(f.theta + wr * normalizeAngle(bk.theta - f.theta)));
      st[j] = tt > 0.0 ? std::sqrt(at * (tt - at) / tt) : 0.0;
      sr[j] = tr > 0.0 ? std::sqrt(ar * (tr - ar) / tr) : 0.0;
    }
    if (b >= 0) out[b] = it->second;
    a = b;
  }
  if (sigma_xy) sigma_xy->swap(st);
  if (sigma_theta) sigma_theta->swap(sr);
  return out;
}

}  // namespace mrslam
