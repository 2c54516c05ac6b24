#include "engine.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace argraph::placement::detail {

using Eigen::Vector2d;
using Eigen::Vector3d;
using scene::Pose;

scene::Pose Segment::At(int k) const {
  switch (kind) {
    case Kind::kTranslate: {
      Pose T = start;
      T.translation() += static_cast<double>(k) * step_m;
      return T;
    }
    case Kind::kRotate: {
      Pose M = Pose::Identity();
      M.linear() = Eigen::AngleAxisd(static_cast<double>(k) * angle_rad, axis).toRotationMatrix();
      M.translation() = center_m - M.linear() * center_m;
      return M * start;
    }
    case Kind::kMove: {
      const double s = static_cast<double>(k) / static_cast<double>(move_n);
      Pose T = start;
      T.linear() = Eigen::Quaterniond::Identity().slerp(s, move_q).toRotationMatrix() * start.linear();
      T.translation() = start.translation() + s * move_t_m;
      return T;
    }
  }
  return start;
}

int Backend::FirstHit(const Segment& seg, int n, std::vector<Vector3d>* contacts_object) {
  for (int k = 1; k <= n; ++k) {
    if (collides(seg.At(k), contacts_object)) return k;
  }
  return 0;
}

Result<void, PlacementError> check_inputs(const std::vector<Vector3d>& points,
                                          const PlacementOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return fail(PlacementError::kInvalidArgument, "placement options: " + why);
  if (points.empty()) {
    return fail(PlacementError::kInvalidArgument, "tested points: none given; expected at least one");
  }
  for (const Vector3d& p : points) {
    if (!p.allFinite()) {
      return fail(PlacementError::kInvalidArgument, "tested points: a point is not finite");
    }
  }
  return {};
}

Engine::Engine(const Pinhole& camera, const std::vector<Vector3d>& points_object_m,
               const PlacementOptions& options, Backend& backend, const StepObserver& observer)
    : camera_(camera), points_(points_object_m), options_(options), backend_(backend),
      observer_(observer) {
  const Gravity& g = options_.gravity;
  screen_gravity_ = g.frame == GravityFrame::kScreen;
  if (screen_gravity_) {
    gravity_screen_ = Vector2d(g.direction.x(), g.direction.y()).normalized();
    gravity_camera_ =
        Vector3d(gravity_screen_.x() / camera_.fx, gravity_screen_.y() / camera_.fy, 0).normalized();
  } else if (g.frame == GravityFrame::kWorld) {
    gravity_camera_ = (g.T_camera_world.linear() * g.direction).normalized();
  } else {
    gravity_camera_ = g.direction.normalized();  // kCamera; kObject is rotated in Drop()
  }
  Vector3d lo = points_.front(), hi = points_.front();
  for (const Vector3d& p : points_) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  size_m_ = std::max((hi - lo).norm(), 1e-9);
}

double Engine::MaxPixelMove(const Pose& a, const Pose& b) const {
  double worst = 0;
  Vector2d ua, ub;
  for (const Vector3d& p : points_) {
    if (!camera_.project(a * p, &ua) || !camera_.project(b * p, &ub)) continue;
    worst = std::max(worst, (ub - ua).norm());
  }
  return worst;
}

bool Engine::AllOffImage(const Pose& T) const {
  Vector2d uv;
  for (const Vector3d& p : points_) {
    if (camera_.project(T * p, &uv) && camera_.in_image(uv)) return false;
  }
  return true;
}

Vector3d Engine::GravityStepAt(const Vector3d& P) const {
  const double z = std::max(P.z(), 1e-9);
  if (screen_gravity_) {
    // Project, step one pixel along the screen direction, back-project at the same z.
    return Vector3d(gravity_screen_.x() * z / camera_.fx, gravity_screen_.y() * z / camera_.fy, 0);
  }
  const Vector3d& g = gravity_camera_;
  const double du = camera_.fx * (g.x() * z - P.x() * g.z()) / (z * z);
  const double dv = camera_.fy * (g.y() * z - P.y() * g.z()) / (z * z);
  const double speed = std::hypot(du, dv);
  if (speed < 1e-12) return g * (z / camera_.fx);  // moving along its ray: a pixel's worth
  double s = 1.0 / speed;
  Vector2d u0, u1;
  camera_.project(P, &u0);
  for (int it = 0; it < 3; ++it) {  // exact one pixel (the projection is not linear)
    if (!camera_.project(P + s * g, &u1)) {
      s *= 0.5;
      continue;
    }
    const double d = (u1 - u0).norm();
    if (d < 1e-15) break;
    s /= d;
  }
  return s * g;
}

bool Engine::TranslationSegment(const Pose& T, Segment* seg) const {
  int best = -1;
  double best_key = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < points_.size(); ++i) {
    const Vector3d P = T * points_[i];
    if (P.z() <= 1e-9) continue;
    double key;
    if (screen_gravity_) {
      key = P.z();  // the nearest point moves fastest
    } else {
      const Vector3d& g = gravity_camera_;
      const double du = camera_.fx * (g.x() * P.z() - P.x() * g.z()) / (P.z() * P.z());
      const double dv = camera_.fy * (g.y() * P.z() - P.y() * g.z()) / (P.z() * P.z());
      key = -std::hypot(du, dv);  // the fastest-moving point
    }
    if (key < best_key) {
      best_key = key;
      best = static_cast<int>(i);
    }
  }
  if (best < 0) return false;  // every point behind the camera
  seg->kind = Segment::Kind::kTranslate;
  seg->start = T;
  seg->step_m = GravityStepAt(T * points_[static_cast<std::size_t>(best)]);
  return true;
}

bool Engine::RotationSegment(const Pose& T, Phase phase, const Vector3d& c1, const Vector3d& c2,
                             Segment* seg) const {
  const Vector3d& G = gravity_camera_;
  Vector3d N = Vector3d::Zero();
  double sum_r = 0;
  for (const Vector3d& p : points_) {
    const Vector3d r = T * p - c1;
    N += r.cross(G);
    sum_r += r.norm();
  }
  const double tiny = 1e-9 * std::max(sum_r, 1e-12);
  Vector3d axis;
  if (phase == Phase::kPoint) {
    if (N.norm() <= tiny) return false;
    axis = N.normalized();
  } else {
    const Vector3d e = (c2 - c1).normalized();
    const double s = N.dot(e);
    if (std::abs(s) <= tiny) return false;
    axis = s > 0 ? e : Vector3d(-e);
  }
  // P_max: the point farthest from the axis (it moves the most).
  double rho_max = 0;
  Vector3d P_max = c1;
  for (const Vector3d& p : points_) {
    const Vector3d P = T * p;
    const Vector3d r = P - c1;
    const double rho = (r - r.dot(axis) * axis).norm();
    if (rho > rho_max) {
      rho_max = rho;
      P_max = P;
    }
  }
  if (rho_max < 1e-12) return false;
  const Vector3d r = P_max - c1;
  const Vector3d G_cc = GravityStepAt(P_max);
  const Vector3d r2 = r + G_cc;
  const double c = std::clamp(r.dot(r2) / (r.norm() * r2.norm()), -1.0, 1.0);
  double theta = std::acos(c);
  // The paper's theta vanishes when the one-pixel step is along the arm; then take the arc
  // of one pixel step at the largest radius (the clamp below still applies).
  const double theta_arc = G_cc.norm() / rho_max;
  if (!(theta > 1e-3 * theta_arc)) theta = theta_arc;
  seg->kind = Segment::Kind::kRotate;
  seg->start = T;
  seg->center_m = c1;
  seg->axis = axis;
  seg->angle_rad = theta;
  return true;
}

void Engine::ClampSegment(Segment* seg, int n) const {
  if (seg->kind == Segment::Kind::kTranslate && screen_gravity_) return;  // exact by construction
  for (int it = 0; it < 12; ++it) {
    double d = MaxPixelMove(seg->At(0), seg->At(1));
    if (n > 1) d = std::max(d, MaxPixelMove(seg->At(n - 1), seg->At(n)));
    if (d <= 1.0 + 1e-12) return;
    const double f = 0.999 / d;
    if (seg->kind == Segment::Kind::kTranslate) {
      seg->step_m *= f;
    } else {
      seg->angle_rad *= f;
    }
  }
}

void Engine::Emit(const Segment& seg, int accepted, StepKind kind) {
  if (!observer_) {
    step_index_ += accepted;
    return;
  }
  for (int j = 1; j <= accepted; ++j) {
    StepEvent ev;
    ev.index = step_index_++;
    ev.kind = kind;
    ev.T_before = seg.At(j - 1);
    ev.T_after = seg.At(j);
    observer_(ev);
  }
}

namespace {

// Adds contacts not already present (closer than eps); returns how many were new.
int merge_contacts(const std::vector<Vector3d>& add, double eps, std::vector<Vector3d>* into) {
  int added = 0;
  for (const Vector3d& a : add) {
    bool dup = false;
    for (const Vector3d& b : *into) {
      if ((a - b).norm() <= eps) {
        dup = true;
        break;
      }
    }
    if (!dup) {
      into->push_back(a);
      ++added;
    }
  }
  return added;
}

// Rank of the contact set (1 point, 2 a line, 3 a plane) with the pivot contacts[0] and the
// contact farthest from it.
int contact_rank(const std::vector<Vector3d>& c, double eps, Vector3d* c2) {
  const Vector3d& c1 = c.front();
  double far = 0;
  *c2 = c1;
  for (const Vector3d& p : c) {
    const double d = (p - c1).norm();
    if (d > far) {
      far = d;
      *c2 = p;
    }
  }
  if (far <= eps) return 1;
  const Vector3d e = (*c2 - c1) / far;
  for (const Vector3d& p : c) {
    const Vector3d r = p - c1;
    if ((r - r.dot(e) * e).norm() > eps) return 3;
  }
  return 2;
}

// Whether `com` projects along G inside the support polygon of `contacts` (camera frame).
// When it does not, *a and *b are the indices of the overhung polygon edge.
bool supported(const std::vector<Vector3d>& contacts, const Vector3d& com, const Vector3d& G, double eps,
               int* a, int* b) {
  const Vector3d e1 = G.unitOrthogonal(), e2 = G.cross(e1);
  std::vector<std::pair<Vector2d, int>> pts;
  for (std::size_t i = 0; i < contacts.size(); ++i) {
    pts.push_back({Vector2d(contacts[i].dot(e1), contacts[i].dot(e2)), static_cast<int>(i)});
  }
  std::sort(pts.begin(), pts.end(), [](const auto& p, const auto& q) {
    return p.first.x() < q.first.x() || (p.first.x() == q.first.x() && p.first.y() < q.first.y());
  });
  auto cross = [](const Vector2d& o, const Vector2d& p, const Vector2d& q) {
    return (p - o).x() * (q - o).y() - (p - o).y() * (q - o).x();
  };
  std::vector<std::pair<Vector2d, int>> hull(2 * pts.size());
  std::size_t k = 0;
  for (std::size_t i = 0; i < pts.size(); ++i) {  // Andrew's monotone chain, counter-clockwise
    while (k >= 2 && cross(hull[k - 2].first, hull[k - 1].first, pts[i].first) <= 0) --k;
    hull[k++] = pts[i];
  }
  for (std::size_t i = pts.size() - 1, t = k + 1; i-- > 0;) {
    while (k >= t && cross(hull[k - 2].first, hull[k - 1].first, pts[i].first) <= 0) --k;
    hull[k++] = pts[i];
  }
  hull.resize(k > 1 ? k - 1 : k);
  if (hull.size() < 3) return true;  // degenerate polygon: leave it to the contact logic
  const Vector2d c(com.dot(e1), com.dot(e2));
  double worst = -eps;
  bool inside = true;
  for (std::size_t i = 0; i < hull.size(); ++i) {
    const auto& p = hull[i];
    const auto& q = hull[(i + 1) % hull.size()];
    const double len = (q.first - p.first).norm();
    if (len <= 0) continue;
    const double d = cross(p.first, q.first, c) / len;  // < 0: outside this edge
    if (d < worst) {
      worst = d;
      inside = false;
      *a = p.second;
      *b = q.second;
    }
  }
  return inside;
}

}  // namespace

PlacementSummary Engine::Drop(const Pose& T_start) {
  PlacementSummary out;
  if (options_.gravity.frame == GravityFrame::kObject) {
    gravity_camera_ = (T_start.linear() * options_.gravity.direction).normalized();
  }
  Pose T = T_start;
  std::vector<Vector3d> contacts;  // object frame
  const double eps = 1e-6 * size_m_;
  auto finish = [&](PlacementStatus status, std::string message) {
    out.status = status;
    out.message = std::move(message);
    out.T_camera_object = T;
    out.contacts_camera_m.clear();
    for (const Vector3d& c : contacts) out.contacts_camera_m.push_back(T * c);
    return out;
  };
  if (backend_.collides(T, &contacts)) {
    return finish(PlacementStatus::kStartedInCollision,
                  std::to_string(contacts.size()) + " tested point(s) collide at the start pose");
  }
  if (backend_.StopsWhenOffImage() && AllOffImage(T)) {
    return finish(PlacementStatus::kLeftImage, "every tested point is off-image at the start pose");
  }
  Phase phase = Phase::kFalling;
  Vector3d c1o = Vector3d::Zero(), c2o = Vector3d::Zero();
  double turned_rad = 0;
  int tips = 0;
  std::vector<Vector3d> fresh;
  while (true) {
    const int done = out.translation_steps + out.rotation_steps;
    if (done >= options_.max_steps) {
      if (phase == Phase::kFalling) {
        return finish(PlacementStatus::kNoSupport,
                      "no support within " + std::to_string(options_.max_steps) + " steps");
      }
      return finish(PlacementStatus::kStepBudgetExhausted,
                    "step budget spent while rotating on " + std::to_string(contacts.size()) +
                        " contact(s)");
    }
    int n = std::min(options_.block_steps, options_.max_steps - done);
    Segment seg;
    StepKind kind = StepKind::kTranslate;
    if (phase == Phase::kFalling) {
      if (!TranslationSegment(T, &seg)) {
        return finish(PlacementStatus::kLeftImage, "every tested point is behind the camera");
      }
    } else {
      kind = phase == Phase::kPoint ? StepKind::kRotateAboutPoint : StepKind::kRotateAboutEdge;
      if (!RotationSegment(T, phase, T * c1o, T * c2o, &seg)) {
        return finish(PlacementStatus::kRested, "balanced on " + std::to_string(contacts.size()) +
                                                    " contact(s): the gravity torque vanishes");
      }
      const double budget = std::min(options_.block_angle_rad,
                                     options_.max_tip_angle_rad - turned_rad + seg.angle_rad);
      n = std::clamp(static_cast<int>(budget / seg.angle_rad), 1, n);
    }
    ClampSegment(&seg, n);
    fresh.clear();
    const int hit = backend_.FirstHit(seg, n, &fresh);
    const int accepted = hit > 0 ? hit - 1 : n;
    Emit(seg, accepted, kind);
    T = seg.At(accepted);
    if (phase == Phase::kFalling) {
      out.translation_steps += accepted;
    } else {
      out.rotation_steps += accepted;
      turned_rad += accepted * seg.angle_rad;
    }
    if (hit == 0) {
      if (phase == Phase::kFalling && backend_.StopsWhenOffImage() && AllOffImage(T)) {
        return finish(PlacementStatus::kLeftImage, "the object fell out of the image");
      }
      if (phase != Phase::kFalling && turned_rad > options_.max_tip_angle_rad) {
        return finish(PlacementStatus::kNoSupport,
                      "tipped over: turned past max_tip_angle_rad without a further contact");
      }
      continue;
    }
    merge_contacts(fresh, eps, &contacts);
    Vector3d c2;
    const int rank = contact_rank(contacts, eps, &c2);
    const int had = phase == Phase::kFalling ? 0 : (phase == Phase::kPoint ? 1 : 2);
    if (rank >= 3) {
      int a = 0, b = 0;
      std::vector<Vector3d> cam;
      for (const Vector3d& c : contacts) cam.push_back(T * c);
      Vector3d com = Vector3d::Zero();
      for (const Vector3d& p : points_) com += T * p;
      com /= static_cast<double>(points_.size());
      if (!options_.check_support || supported(cam, com, gravity_camera_, eps, &a, &b)) {
        return finish(PlacementStatus::kRested, "at rest on " + std::to_string(contacts.size()) + " contacts");
      }
      if (++tips > 32) {
        return finish(PlacementStatus::kRested, "at rest: still overhanging after 32 tips");
      }
      // Tip about the overhung edge: it becomes the contact edge.
      const Vector3d ca = contacts[static_cast<std::size_t>(a)], cb = contacts[static_cast<std::size_t>(b)];
      contacts = {ca, cb};
      phase = Phase::kEdge;
      c1o = ca;
      c2o = cb;
      turned_rad = 0;
      continue;
    }
    if (rank <= had) {
      return finish(PlacementStatus::kRested,
                    "at rest: rotation blocked by a contact that adds no support");
    }
    phase = rank == 1 ? Phase::kPoint : Phase::kEdge;
    c1o = contacts.front();
    c2o = c2;
    turned_rad = 0;
  }
}

PlacementSummary Engine::Move(const Pose& T_start, const Vector3d& translation_m,
                              const Eigen::Quaterniond& rotation) {
  PlacementSummary out;
  Pose T = T_start;
  std::vector<Vector3d> contacts;
  auto finish = [&](PlacementStatus status, std::string message) {
    out.status = status;
    out.message = std::move(message);
    out.T_camera_object = T;
    for (const Vector3d& c : contacts) out.contacts_camera_m.push_back(T * c);
    return out;
  };
  if (backend_.collides(T, &contacts)) {
    return finish(PlacementStatus::kStartedInCollision, "a tested point collides at the start pose");
  }
  Segment seg;
  seg.kind = Segment::Kind::kMove;
  seg.start = T_start;
  seg.move_t_m = translation_m;
  seg.move_q = rotation.normalized();
  seg.move_n = 1;
  seg.move_n = std::max(1, static_cast<int>(std::ceil(MaxPixelMove(seg.At(0), seg.At(1)))));
  for (int it = 0; it < 12; ++it) {  // the path may curve: check first, middle and last steps
    const int n = seg.move_n;
    double d = MaxPixelMove(seg.At(0), seg.At(1));
    d = std::max(d, MaxPixelMove(seg.At(n / 2), seg.At(n / 2 + 1)));
    d = std::max(d, MaxPixelMove(seg.At(n - 1), seg.At(n)));
    if (d <= 1.0 + 1e-9) break;
    seg.move_n = static_cast<int>(std::ceil(n * d * 1.01));
  }
  const int n = std::min(seg.move_n, options_.max_steps);
  const int hit = backend_.FirstHit(seg, n, &contacts);
  const int accepted = hit > 0 ? hit - 1 : n;
  Emit(seg, accepted, StepKind::kMove);
  T = seg.At(accepted);
  out.translation_steps = accepted;
  if (hit > 0) return finish(PlacementStatus::kStoppedAtContact, "stopped at the first contact");
  if (n < seg.move_n) {
    return finish(PlacementStatus::kStepBudgetExhausted,
                  "the move needs " + std::to_string(seg.move_n) + " one-pixel steps, more than max_steps");
  }
  return finish(PlacementStatus::kMoveCompleted, "moved without contact");
}

}  // namespace argraph::placement::detail
