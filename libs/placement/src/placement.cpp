#include "argraph/placement/placement.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>

#include "engine.h"

namespace argraph::placement {

using Eigen::Vector3d;
using scene::Pose;

const char* to_string(PlacementStatus status) {
  switch (status) {
    case PlacementStatus::kRested: return "rested";
    case PlacementStatus::kNoSupport: return "no_support";
    case PlacementStatus::kLeftImage: return "left_image";
    case PlacementStatus::kStartedInCollision: return "started_in_collision";
    case PlacementStatus::kStepBudgetExhausted: return "step_budget_exhausted";
    case PlacementStatus::kStoppedAtContact: return "stopped_at_contact";
    case PlacementStatus::kMoveCompleted: return "move_completed";
  }
  return "unknown";
}

bool PlacementOptions::IsValid(std::string* error) const {
  auto bad = [&](const std::string& why) {
    if (error) *error = why;
    return false;
  };
  if (max_steps < 1) return bad("max_steps must be >= 1");
  if (!(max_tip_angle_rad > 0)) return bad("max_tip_angle_rad must be > 0");
  if (block_steps < 1) return bad("block_steps must be >= 1");
  if (!(block_angle_rad > 0) || block_angle_rad > 1.0) {
    return bad("block_angle_rad must be in (0, 1] radians");
  }
  if (!gravity.direction.allFinite()) return bad("gravity direction must be finite");
  const double len = gravity.frame == GravityFrame::kScreen ? gravity.direction.head<2>().norm()
                                                            : gravity.direction.norm();
  if (!(len > 1e-12)) return bad("gravity direction must not be zero");
  if (!gravity.T_camera_world.matrix().allFinite()) return bad("T_camera_world must be finite");
  return true;
}

namespace {

// Depth-based back end: point queries per tested point; in kFast a hierarchical search over
// groups of points x ranges of steps with conservative swept bounds.
class DepthBackend : public detail::Backend {
 public:
  DepthBackend(const DepthCollider& collider, const std::vector<Vector3d>& points, bool fast)
      : collider_(collider), points_(points), fast_(fast) {
    if (fast_) {
      perm_.resize(points_.size());
      std::iota(perm_.begin(), perm_.end(), 0);
      nodes_.reserve(2 * points_.size());
      Build(0, static_cast<int>(points_.size()));
    }
  }

  bool collides(const Pose& T, std::vector<Vector3d>* contacts) override {
    bool any = false;
    for (const Vector3d& p : points_) {
      if (collider_.point_collides(T * p)) {
        any = true;
        if (contacts) contacts->push_back(p);
      }
    }
    return any;
  }

  int FirstHit(const detail::Segment& seg, int n, std::vector<Vector3d>* contacts) override {
    if (!fast_ || seg.kind == detail::Segment::Kind::kMove) return Backend::FirstHit(seg, n, contacts);
    best_ = n + 1;
    hits_.clear();
    seg_ = &seg;
    Search(0, 1, n);
    if (best_ > n) return 0;
    for (int i : hits_) contacts->push_back(points_[static_cast<std::size_t>(i)]);
    return best_;
  }

 private:
  struct Node {
    Vector3d center;
    double radius = 0;
    int begin = 0, end = 0, left = -1, right = -1;
  };

  int Build(int begin, int end) {
    const int id = static_cast<int>(nodes_.size());
    nodes_.emplace_back();
    Vector3d lo = points_[static_cast<std::size_t>(perm_[static_cast<std::size_t>(begin)])], hi = lo;
    for (int i = begin; i < end; ++i) {
      const Vector3d& p = points_[static_cast<std::size_t>(perm_[static_cast<std::size_t>(i)])];
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    Node node;
    node.center = 0.5 * (lo + hi);
    for (int i = begin; i < end; ++i) {
      node.radius = std::max(
          node.radius, (points_[static_cast<std::size_t>(perm_[static_cast<std::size_t>(i)])] - node.center).norm());
    }
    node.begin = begin;
    node.end = end;
    if (end - begin > 1) {
      int axis;
      (hi - lo).maxCoeff(&axis);
      const int mid = (begin + end) / 2;
      std::nth_element(perm_.begin() + begin, perm_.begin() + mid, perm_.begin() + end,
                       [&](int a, int b) {
                         return points_[static_cast<std::size_t>(a)][axis] < points_[static_cast<std::size_t>(b)][axis];
                       });
      node.left = Build(begin, mid);
      node.right = Build(mid, end);
    }
    nodes_[static_cast<std::size_t>(id)] = node;
    return id;
  }

  // Conservative: true only when no point of the node collides at any step of [k0, k1].
  bool SweptFree(const Node& node, int k0, int k1, double* z_center) {
    const detail::Segment& seg = *seg_;
    const Vector3d a = seg.At(k0) * node.center;
    const Vector3d b = seg.At(k1) * node.center;
    *z_center = a.z();
    Vector3d lo = a.cwiseMin(b), hi = a.cwiseMax(b);
    if (seg.kind == detail::Segment::Kind::kRotate && k1 > k0) {
      // The arc from a to b lies in the triangle (a, b, t), t where the end tangents meet.
      const double half = 0.5 * (k1 - k0) * seg.angle_rad;
      const Vector3d r0 = a - seg.center_m;
      const Vector3d h = r0.dot(seg.axis) * seg.axis;
      const Vector3d t =
          seg.center_m + h + (Eigen::AngleAxisd(half, seg.axis) * (r0 - h)) / std::cos(half);
      lo = lo.cwiseMin(t);
      hi = hi.cwiseMax(t);
    }
    const double pad = node.radius + 1e-12;
    lo.array() -= pad;
    hi.array() += pad;
    if (!(lo.z() > 1e-6)) return false;  // reaches behind the camera: decide point by point
    const Pinhole& cam = collider_.camera();
    double u0 = 1e300, u1 = -1e300, v0 = 1e300, v1 = -1e300;
    for (int c = 0; c < 8; ++c) {
      const Vector3d q((c & 1) ? hi.x() : lo.x(), (c & 2) ? hi.y() : lo.y(), (c & 4) ? hi.z() : lo.z());
      const double u = cam.fx * q.x() / q.z() + cam.cx, v = cam.fy * q.y() / q.z() + cam.cy;
      u0 = std::min(u0, u);
      u1 = std::max(u1, u);
      v0 = std::min(v0, v);
      v1 = std::max(v1, v);
    }
    return collider_.region_free(u0, u1, v0, v1, hi.z());
  }

  void Search(int node_id, int k0, int k1) {
    if (k0 > best_) return;
    k1 = std::min(k1, best_);
    const Node& node = nodes_[static_cast<std::size_t>(node_id)];
    const bool leaf = node.left < 0;
    if (leaf && k0 == k1) {
      const int idx = perm_[static_cast<std::size_t>(node.begin)];
      if (collider_.point_collides(seg_->At(k0) * points_[static_cast<std::size_t>(idx)])) {
        if (k0 < best_) {
          best_ = k0;
          hits_.clear();
        }
        hits_.push_back(idx);
      }
      return;
    }
    double zc = 1;
    if (SweptFree(node, k0, k1, &zc)) return;
    bool split_time;
    if (leaf) {
      split_time = true;
    } else if (k0 == k1) {
      split_time = false;
    } else {
      // Steps move a point at most one pixel: compare the range's sweep with the group size.
      const double node_px = node.radius * collider_.camera().fx / std::max(zc, 1e-6);
      split_time = (k1 - k0) > node_px;
    }
    if (split_time) {
      const int mid = k0 + (k1 - k0) / 2;
      Search(node_id, k0, mid);
      Search(node_id, mid + 1, k1);
    } else {
      Search(node.left, k0, k1);
      Search(node.right, k0, k1);
    }
  }

  const DepthCollider& collider_;
  const std::vector<Vector3d>& points_;
  bool fast_;
  std::vector<int> perm_;
  std::vector<Node> nodes_;
  const detail::Segment* seg_ = nullptr;
  int best_ = 0;
  std::vector<int> hits_;
};

template <class Run>
Result<PlacementSummary, PlacementError> run_on_depth(const DepthCollider& collider,
                                                      const std::vector<Vector3d>& points,
                                                      const PlacementOptions& options, Run run) {
  auto ok = detail::check_inputs(points, options);
  if (!ok) return unexpected(ok.error());
  const auto t0 = std::chrono::steady_clock::now();
  const std::uint64_t p0 = collider.point_queries(), r0 = collider.region_queries(),
                      t0_reads = collider.region_tile_reads();
  DepthBackend backend(collider, points, options.mode == PlacementMode::kFast);
  PlacementSummary s = run(backend);
  s.point_queries = collider.point_queries() - p0;
  s.region_queries = collider.region_queries() - r0;
  s.region_tile_reads = collider.region_tile_reads() - t0_reads;
  s.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return s;
}

}  // namespace

Result<PlacementSummary, PlacementError> drop_on_depth(const DepthCollider& collider,
                                                      const std::vector<Vector3d>& points,
                                                      const Pose& T_camera_object,
                                                      const PlacementOptions& options,
                                                      const StepObserver& observer) {
  return run_on_depth(collider, points, options, [&](detail::Backend& backend) {
    detail::Engine engine(collider.camera(), points, options, backend, observer);
    return engine.Drop(T_camera_object);
  });
}

Result<PlacementSummary, PlacementError> move_on_depth(const DepthCollider& collider,
                                                      const std::vector<Vector3d>& points,
                                                      const Pose& T_camera_start,
                                                      const Vector3d& translation_camera_m,
                                                      const Eigen::Quaterniond& rotation_camera,
                                                      const PlacementOptions& options,
                                                      const StepObserver& observer) {
  if (!translation_camera_m.allFinite() || !rotation_camera.coeffs().allFinite() ||
      rotation_camera.norm() < 1e-12) {
    return fail(PlacementError::kInvalidArgument,
                "move: translation must be finite and the rotation a non-zero quaternion");
  }
  return run_on_depth(collider, points, options, [&](detail::Backend& backend) {
    detail::Engine engine(collider.camera(), points, options, backend, observer);
    return engine.Move(T_camera_start, translation_camera_m, rotation_camera);
  });
}

}  // namespace argraph::placement
