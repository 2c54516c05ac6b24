#pragma once
// Model-based collision (paper section 5): the virtual object's mesh against registered
// meshes of real objects, with FCL (hierarchical bounding volumes, OBB-RSS). Unlike the
// depth-based test it knows what lies behind a real surface, so it can place objects behind
// real ones; it needs registered models and its cost grows with their size.
//
// Frames: real objects are registered with T_camera_real; queries take T_camera_object;
// contact positions and normals are in the camera frame, metres.
// Thread-safety: not thread-safe (FCL objects are updated in place per query).

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include <argraph/core/expected.h>
#include <argraph/placement/depth_collider.h>
#include <argraph/placement/mesh.h>
#include <argraph/placement/placement.h>
#include <argraph/scene/pose.h>

namespace argraph::placement {

/// One contact between the virtual object and a real one.
struct ModelContact {
  std::string real_id;                 // which real object
  Eigen::Vector3d position_camera_m;   // a point of the intersection
  Eigen::Vector3d normal_camera;       // contact normal (FCL: from the object to the real one)
  double penetration_m = 0;            // penetration depth at this contact (>= 0)
};

class ModelCollider {
 public:
  /// Builds the BVH of the virtual object's mesh (object frame, metres). kInvalidArgument
  /// when it has no triangles.
  static Result<ModelCollider, PlacementError> create(const Mesh& object_mesh);
  ModelCollider(ModelCollider&&) noexcept;
  ModelCollider& operator=(ModelCollider&&) noexcept;
  ~ModelCollider();

  /// Registers a real object (mesh in its own frame, metres) at T_camera_real.
  Result<void, PlacementError> add_real_object(const std::string& id, const Mesh& mesh,
                                             const scene::Pose& T_camera_real);
  std::size_t real_object_count() const;

  /// True when the object at T_camera_object intersects any real object. When contacts is
  /// not null, it receives up to max_contacts contacts per real object. Counts one query.
  bool collides(const scene::Pose& T_camera_object, std::vector<ModelContact>* contacts = nullptr,
                int max_contacts = 16) const;

  std::uint64_t queries() const;
  void reset_counters() const;

 private:
  struct Impl;
  explicit ModelCollider(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

/// The paper's placement with model-based collision: the same one-pixel stepping (the step
/// sizes come from `camera` and the object's tested points) but each step asks FCL; contact
/// points are FCL's intersection points, carried with the object to the last free pose.
/// kPaper stepping only (options.mode is ignored). Off-image does not stop the fall.
Result<PlacementSummary, PlacementError> drop_on_models(const ModelCollider& collider,
                                                       const Pinhole& camera,
                                                       const std::vector<Eigen::Vector3d>& points_object_m,
                                                       const scene::Pose& T_camera_object,
                                                       const PlacementOptions& options = {},
                                                       const StepObserver& observer = {});

/// Mixing both (the paper's trade-off): the depth map for the static background and
/// registered models for (tracked, moving) real objects. A step collides when a tested point
/// collides with the depth map or the mesh intersects a real model; contacts come from both.
/// Paper stepping (options.mode is ignored); off-image points follow depth_collider's options
/// and, as in drop_on_depth, a fall ends when every tested point has left the image.
Result<PlacementSummary, PlacementError> drop_on_depth_and_models(
    const DepthCollider& depth, const ModelCollider& models,
    const std::vector<Eigen::Vector3d>& points_object_m, const scene::Pose& T_camera_object,
    const PlacementOptions& options = {}, const StepObserver& observer = {});

}  // namespace argraph::placement
