// Model-based collision with FCL: the only translation unit that includes FCL.
#include "argraph/placement/model_collider.h"

#include <chrono>

#include <fcl/geometry/bvh/BVH_model.h>
#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/collision_object.h>

#include "engine.h"

namespace argraph::placement {

using Eigen::Vector3d;
using scene::Pose;
using Model = fcl::BVHModel<fcl::OBBRSSd>;

namespace {

Result<std::shared_ptr<Model>, PlacementError> build_bvh(const Mesh& mesh, const std::string& what) {
  if (mesh.triangles.empty() || mesh.vertices_m.empty()) {
    return fail(PlacementError::kInvalidArgument, what + ": the mesh has no triangles");
  }
  std::vector<fcl::Vector3d> vertices(mesh.vertices_m.begin(), mesh.vertices_m.end());
  std::vector<fcl::Triangle> triangles;
  triangles.reserve(mesh.triangles.size());
  const int nv = static_cast<int>(vertices.size());
  for (const auto& t : mesh.triangles) {
    if (t[0] < 0 || t[1] < 0 || t[2] < 0 || t[0] >= nv || t[1] >= nv || t[2] >= nv) {
      return fail(PlacementError::kInvalidArgument, what + ": a triangle indexes a missing vertex");
    }
    triangles.emplace_back(t[0], t[1], t[2]);
  }
  auto model = std::make_shared<Model>();
  if (model->beginModel() != fcl::BVH_OK || model->addSubModel(vertices, triangles) != fcl::BVH_OK ||
      model->endModel() != fcl::BVH_OK) {
    return fail(PlacementError::kBackend, what + ": FCL could not build the BVH");
  }
  return model;
}

}  // namespace

struct ModelCollider::Impl {
  std::shared_ptr<Model> object_model;
  std::unique_ptr<fcl::CollisionObjectd> object;
  struct Real {
    std::string id;
    std::unique_ptr<fcl::CollisionObjectd> object;
  };
  std::vector<Real> reals;
  mutable std::uint64_t queries = 0;
};

ModelCollider::ModelCollider(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
ModelCollider::ModelCollider(ModelCollider&&) noexcept = default;
ModelCollider& ModelCollider::operator=(ModelCollider&&) noexcept = default;
ModelCollider::~ModelCollider() = default;

Result<ModelCollider, PlacementError> ModelCollider::create(const Mesh& object_mesh) {
  auto model = build_bvh(object_mesh, "virtual object");
  if (!model) return unexpected(model.error());
  auto impl = std::make_unique<Impl>();
  impl->object_model = *model;
  impl->object = std::make_unique<fcl::CollisionObjectd>(impl->object_model);
  return ModelCollider(std::move(impl));
}

Result<void, PlacementError> ModelCollider::add_real_object(const std::string& id, const Mesh& mesh,
                                                          const Pose& T_camera_real) {
  if (!T_camera_real.matrix().allFinite()) {
    return fail(PlacementError::kInvalidArgument, "real object '" + id + "': pose is not finite");
  }
  auto model = build_bvh(mesh, "real object '" + id + "'");
  if (!model) return unexpected(model.error());
  Impl::Real real;
  real.id = id;
  real.object = std::make_unique<fcl::CollisionObjectd>(*model, fcl::Transform3d(T_camera_real.matrix()));
  real.object->computeAABB();
  impl_->reals.push_back(std::move(real));
  return {};
}

std::size_t ModelCollider::real_object_count() const { return impl_->reals.size(); }
std::uint64_t ModelCollider::queries() const { return impl_->queries; }
void ModelCollider::reset_counters() const { impl_->queries = 0; }

bool ModelCollider::collides(const Pose& T_camera_object, std::vector<ModelContact>* contacts,
                             int max_contacts) const {
  ++impl_->queries;
  impl_->object->setTransform(fcl::Transform3d(T_camera_object.matrix()));
  impl_->object->computeAABB();
  bool any = false;
  for (const Impl::Real& real : impl_->reals) {
    fcl::CollisionRequestd request(contacts ? static_cast<std::size_t>(std::max(1, max_contacts)) : 1,
                                   contacts != nullptr);
    fcl::CollisionResultd result;
    fcl::collide(impl_->object.get(), real.object.get(), request, result);
    if (!result.isCollision()) continue;
    any = true;
    if (!contacts) return true;
    for (std::size_t i = 0; i < result.numContacts(); ++i) {
      const fcl::Contactd& c = result.getContact(i);
      contacts->push_back({real.id, c.pos, c.normal, std::max(0.0, c.penetration_depth)});
    }
  }
  return any;
}

namespace {

class ModelBackend : public detail::Backend {
 public:
  explicit ModelBackend(const ModelCollider& collider) : collider_(collider) {}
  bool collides(const Pose& T, std::vector<Vector3d>* contacts_object) override {
    scratch_.clear();
    if (!collider_.collides(T, contacts_object ? &scratch_ : nullptr)) return false;
    if (contacts_object) {
      const Pose inv = T.inverse();
      for (const ModelContact& c : scratch_) contacts_object->push_back(inv * c.position_camera_m);
    }
    return true;
  }
  bool StopsWhenOffImage() const override { return false; }

 private:
  const ModelCollider& collider_;
  std::vector<ModelContact> scratch_;
};

// Depth map and models together: either one's collision stops a step.
class MixedBackend : public detail::Backend {
 public:
  MixedBackend(const DepthCollider& depth, const ModelCollider& models, const std::vector<Vector3d>& points)
      : depth_(depth), models_(models), points_(points) {}
  bool StopsWhenOffImage() const override { return true; }
  bool collides(const Pose& T, std::vector<Vector3d>* contacts_object) override {
    bool any = false;
    for (const Vector3d& p : points_) {
      if (depth_.point_collides(T * p)) {
        any = true;
        if (contacts_object) contacts_object->push_back(p);
      }
    }
    return models_.collides(T, contacts_object) || any;
  }

 private:
  const DepthCollider& depth_;
  ModelBackend models_;
  const std::vector<Vector3d>& points_;
};

}  // namespace

Result<PlacementSummary, PlacementError> drop_on_models(const ModelCollider& collider,
                                                       const Pinhole& camera,
                                                       const std::vector<Vector3d>& points,
                                                       const Pose& T_camera_object,
                                                       const PlacementOptions& options,
                                                       const StepObserver& observer) {
  std::string why;
  if (!camera.IsValid(&why)) return fail(PlacementError::kInvalidArgument, "camera: " + why);
  auto ok = detail::check_inputs(points, options);
  if (!ok) return unexpected(ok.error());
  PlacementOptions paper = options;
  paper.mode = PlacementMode::kPaper;
  const auto t0 = std::chrono::steady_clock::now();
  const std::uint64_t q0 = collider.queries();
  ModelBackend backend(collider);
  detail::Engine engine(camera, points, paper, backend, observer);
  PlacementSummary s = engine.Drop(T_camera_object);
  s.point_queries = collider.queries() - q0;
  s.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return s;
}

Result<PlacementSummary, PlacementError> drop_on_depth_and_models(const DepthCollider& depth,
                                                                 const ModelCollider& models,
                                                                 const std::vector<Vector3d>& points,
                                                                 const Pose& T_camera_object,
                                                                 const PlacementOptions& options,
                                                                 const StepObserver& observer) {
  auto ok = detail::check_inputs(points, options);
  if (!ok) return unexpected(ok.error());
  PlacementOptions paper = options;
  paper.mode = PlacementMode::kPaper;
  const auto t0 = std::chrono::steady_clock::now();
  const std::uint64_t q0 = models.queries(), p0 = depth.point_queries();
  MixedBackend backend(depth, models, points);
  detail::Engine engine(depth.camera(), points, paper, backend, observer);
  PlacementSummary s = engine.Drop(T_camera_object);
  s.point_queries = (models.queries() - q0) + (depth.point_queries() - p0);
  s.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return s;
}

}  // namespace argraph::placement
