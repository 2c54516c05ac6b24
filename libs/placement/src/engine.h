#pragma once
// Internal: the stepping engine shared by depth- and model-based placement. Not installed.

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "argraph/placement/depth_collider.h"
#include "argraph/placement/placement.h"

namespace argraph::placement::detail {

/// A sequence of poses T_k, k = 0..n, from `start`: a constant translation step, a constant
/// rotation step about a fixed axis, or an interpolated move.
struct Segment {
  enum class Kind { kTranslate, kRotate, kMove } kind = Kind::kTranslate;
  scene::Pose start = scene::Pose::Identity();
  Eigen::Vector3d step_m = Eigen::Vector3d::Zero();    // kTranslate: per step, camera frame
  Eigen::Vector3d center_m = Eigen::Vector3d::Zero();  // kRotate: a point of the axis
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();     // kRotate: unit axis
  double angle_rad = 0;                                // kRotate: per step
  // kMove: T_k = translate(k/n * t) * slerp(k/n) * start, rotation about the object origin.
  Eigen::Vector3d move_t_m = Eigen::Vector3d::Zero();
  Eigen::Quaterniond move_q = Eigen::Quaterniond::Identity();
  int move_n = 1;

  scene::Pose At(int k) const;
};

/// What the engine asks of a collision back end.
class Backend {
 public:
  virtual ~Backend() = default;
  /// True when the object collides at T; appends the contacts (object frame) to *contacts.
  virtual bool collides(const scene::Pose& T, std::vector<Eigen::Vector3d>* contacts_object) = 0;
  /// The first k in [1, n] at which seg.At(k) collides (contacts at that k appended), or 0.
  /// The default steps one by one.
  virtual int FirstHit(const Segment& seg, int n, std::vector<Eigen::Vector3d>* contacts_object);
  /// Whether the off-image test ends a fall (depth-based: yes).
  virtual bool StopsWhenOffImage() const { return true; }
};

/// Runs drops and moves; see placement.h for the behaviour.
class Engine {
 public:
  Engine(const Pinhole& camera, const std::vector<Eigen::Vector3d>& points_object_m,
         const PlacementOptions& options, Backend& backend, const StepObserver& observer);
  PlacementSummary Drop(const scene::Pose& T_start);
  PlacementSummary Move(const scene::Pose& T_start, const Eigen::Vector3d& translation_m,
                        const Eigen::Quaterniond& rotation);

  /// Largest image displacement (pixels) of any tested point in front of the camera between
  /// two poses.
  double MaxPixelMove(const scene::Pose& a, const scene::Pose& b) const;

 private:
  enum class Phase { kFalling, kPoint, kEdge };
  bool AllOffImage(const scene::Pose& T) const;
  Eigen::Vector3d GravityStepAt(const Eigen::Vector3d& p_camera_m) const;
  bool TranslationSegment(const scene::Pose& T, Segment* seg) const;
  // Returns false when the torque vanishes (balanced).
  bool RotationSegment(const scene::Pose& T, Phase phase, const Eigen::Vector3d& c1,
                       const Eigen::Vector3d& c2, Segment* seg) const;
  void ClampSegment(Segment* seg, int n) const;
  void Emit(const Segment& seg, int accepted, StepKind kind);

  Pinhole camera_;
  const std::vector<Eigen::Vector3d>& points_;
  PlacementOptions options_;
  Backend& backend_;
  const StepObserver& observer_;
  Eigen::Vector3d gravity_camera_ = Eigen::Vector3d::UnitY();  // unit, camera frame
  Eigen::Vector2d gravity_screen_ = Eigen::Vector2d::UnitY();  // unit, pixels
  bool screen_gravity_ = true;
  double size_m_ = 1;  // bounding-box diagonal of the tested points
  int step_index_ = 0;
};

/// Checks options and points; an error message when they are unusable.
Result<void, PlacementError> check_inputs(const std::vector<Eigen::Vector3d>& points,
                                          const PlacementOptions& options);

}  // namespace argraph::placement::detail
